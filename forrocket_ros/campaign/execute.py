"""
Where the runs execute: in this process, on a local Dask cluster, or on an existing one.

``execute(config, spec, indices, on_row, workers, scheduler)`` calls ``on_row(row)`` for
each run as it finishes (in completion order) and returns the number of rows delivered.

- ``scheduler='tcp://HOST:PORT'``: a running Dask cluster (``dask scheduler`` + ``dask
  worker``); its workers must import the same forrocket_ros;
- ``workers=W >= 1``: a ``distributed.LocalCluster`` of W worker processes (one thread each)
  started for this campaign and stopped after it;
- ``workers=0``: no Dask, every run in this process (debugging, tiny campaigns).

Every run is its own task (a flight costs 0.1 s or more, far above Dask's ~1 ms per task).
The config is scattered to the workers once. A run cannot fail the campaign
(``runner.run_one`` turns an exception into a row); a task that still fails (a worker that
died) becomes an 'error' row with the reason.
"""
import logging
import uuid

from forrocket_ros.campaign.inputs import draw
from forrocket_ros.campaign.runner import run_one


def run_index(config, spec, index):
    """Return the row of run ``index`` (the task every worker runs)."""
    return run_one(config, spec, draw(spec, index))


def _failed(spec, index, exc):
    inputs = draw(spec, index)
    row = {'index': index, 'sample': inputs.sample, 'seed': inputs.seed,
           'recovery': inputs.recovery, 'status': 'error',
           'error': f'task failed: {type(exc).__name__}: {exc}'}
    row.update(inputs.values)
    if spec.faults:
        row['faults_drawn'] = ';'.join(f.id for f in inputs.faults.faults)
    return row


def execute(config, spec, indices, on_row, workers=1, scheduler=None, connect_timeout=30.0,
            client=None):
    """
    Run ``indices`` of ``spec`` on ``config``; see the module docstring.

    ``client``: an already connected ``distributed.Client`` to use (left open).
    """
    indices = list(indices)
    if not indices:
        return 0
    if client is None and scheduler is None and workers == 0:
        for i in indices:
            on_row(run_index(config, spec, i))
        return len(indices)
    from distributed import as_completed, Client, LocalCluster
    cluster = None
    own = client is None
    if client is not None:
        pass
    elif scheduler is not None:
        client = Client(scheduler, timeout=connect_timeout)
    else:
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.ERROR)
        client = Client(cluster)
    n = 0
    futures = []
    try:
        cfg = client.scatter(config, broadcast=True)
        token = uuid.uuid4().hex[:12]
        futures = [client.submit(run_index, cfg, spec, i, pure=False, key=f'run-{i}-{token}')
                   for i in indices]
        index_of = {f.key: i for f, i in zip(futures, indices)}
        for fut in as_completed(futures):
            try:
                row = fut.result()
            except Exception as exc:   # noqa: BLE001 (a lost task is a row)
                row = _failed(spec, index_of[fut.key], exc)
            fut.release()
            on_row(row)
            n += 1
    finally:
        for f in futures:
            f.cancel()
        if own:
            client.close()
        if cluster is not None:
            cluster.close()
    return n
