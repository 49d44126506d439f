"""
The shared ``main()`` of the package's ROS nodes: signals, spinning and an orderly shutdown.

Jazzy's idiom (``rclpy.init()`` ... ``finally: rclpy.try_shutdown()``) with our own SIGINT and
SIGTERM handlers, so a signal never shuts the context down from inside an rclpy call.
"""
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions


def stop_on_signals():
    """
    Make SIGINT and SIGTERM set the returned ``threading.Event`` (instead of interrupting).

    rclpy's own handlers shut the context down from inside the signal, which races with
    whatever rclpy call is in progress (an ``RCLError`` instead of a clean exit, now and
    then); with these, :func:`spin_until_signal` sees the flag within its period and the
    caller shuts rclpy down in order. Install before creating the node.
    """
    stop = threading.Event()

    def handler(signum, frame):
        stop.set()

    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, handler)
    return stop


def warn_unknown_overrides(node):
    """
    Warn, by name, about every parameter override (``-p``, params file) the node never declared.

    Call after declaring the parameters. rclpy keeps such overrides silently; a misspelt
    ``-p mian_altitude:=300`` would otherwise be lost without a word. Returns the names.
    """
    import difflib
    overrides = getattr(node, '_parameter_overrides', {}) or {}
    declared = set(node._parameters)
    unknown = sorted(set(overrides) - declared)
    for name in unknown:
        close = difflib.get_close_matches(name, sorted(declared), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ''
        node.get_logger().warning(
            f"unknown parameter '{name}' ignored{hint}: {node.get_name()} declares no such "
            "parameter ('ros2 param list' shows them)")
    return unknown


def spin_until_signal(node, stop, period=0.1):
    """
    Spin ``node`` in this thread until ``stop`` is set or rclpy shuts down (period [s]).

    Also stops when the node sets its ``exit_requested`` event (a ``threading.Event``), if
    it has one (the sim node's ``after_landing:=exit``).
    """
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    done = getattr(node, 'exit_requested', None) or threading.Event()
    try:
        while not stop.is_set() and not done.is_set() and rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=period)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def run_node(create, errors, error_prefix, args=None, start=None, finish=None):
    """
    Create a node, spin it until SIGINT/SIGTERM, shut down in order; return the exit code.

    ``create()`` returns the node; ``start(node)``, if given, runs after creation and
    ``finish(node)`` before ``destroy_node()``. An exception of a type in ``errors`` is
    printed after ``error_prefix`` on stderr and gives exit code 2; a signal gives 0.
    """
    stop = stop_on_signals()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = create()
        if start is not None:
            start(node)
        spin_until_signal(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except errors as exc:
        print(f'{error_prefix}{exc}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            if finish is not None:
                finish(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
