"""
Campaign statistics: per-result moments and percentiles, landing ellipses, the summary.

Pure Python (no numpy), so the tests can check it against numpy independently.

Landing ellipse of a set of (east, north) points [m]: centre = the mean; covariance with the
n - 1 denominator; its eigenvalues l1 >= l2 give the k-sigma ellipse semi-axes
``k sqrt(l1)``, ``k sqrt(l2)``; the major axis points ``azimuth_deg`` clockwise from true
north. For a 2-D normal distribution the k-sigma ellipse holds ``1 - exp(-k^2 / 2)`` of the
points: 39.3 % (1 sigma), 86.5 % (2 sigma), 98.9 % (3 sigma); ``inside`` reports the fraction
of the campaign's own points inside each.
"""
import math

SIGMAS = (1, 2, 3)
PERCENTILES = (1, 5, 50, 95, 99)


def percentile(sorted_values, q):
    """Return the q-th percentile [0..100] of sorted values (numpy's default 'linear')."""
    n = len(sorted_values)
    if n == 0:
        return None
    pos = (n - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, n - 1)
    frac = pos - lo
    return sorted_values[lo] + (sorted_values[hi] - sorted_values[lo]) * frac


def describe(values):
    """Return {count, mean, std (n-1), min, max, p1, p5, p50, p95, p99} of finite values."""
    xs = sorted(v for v in values if v is not None and math.isfinite(v))
    n = len(xs)
    out = {'count': n}
    if n == 0:
        return out
    mean = math.fsum(xs) / n
    var = math.fsum((x - mean) ** 2 for x in xs) / (n - 1) if n > 1 else 0.0
    out.update(mean=mean, std=math.sqrt(var), min=xs[0], max=xs[-1])
    for q in PERCENTILES:
        out[f'p{q}'] = percentile(xs, q)
    return out


def covariance(points):
    """Return (mean_e, mean_n, c_ee, c_en, c_nn) of (east, north) points (n - 1 denominator)."""
    n = len(points)
    me = math.fsum(p[0] for p in points) / n
    mn = math.fsum(p[1] for p in points) / n
    if n < 2:
        return me, mn, 0.0, 0.0, 0.0
    d = n - 1
    cee = math.fsum((p[0] - me) ** 2 for p in points) / d
    cen = math.fsum((p[0] - me) * (p[1] - mn) for p in points) / d
    cnn = math.fsum((p[1] - mn) ** 2 for p in points) / d
    return me, mn, cee, cen, cnn


def ellipse(points, sigmas=SIGMAS):
    """
    Return the landing ellipses of (east, north) points [m] (see the module docstring).

    Keys: ``count``, ``center_east``, ``center_north`` [m], ``covariance`` [[ee, en], [en,
    nn]] [m^2], ``azimuth_deg`` (major axis, clockwise from north, 0..180), and per k in
    ``sigmas`` ``'{k}sigma'``: {semi_major, semi_minor [m], inside [fraction]}.
    """
    pts = [(e, n) for e, n in points if math.isfinite(e) and math.isfinite(n)]
    if not pts:
        return {'count': 0}
    me, mn, cee, cen, cnn = covariance(pts)
    tr, det = cee + cnn, cee * cnn - cen * cen
    disc = math.sqrt(max(0.0, tr * tr / 4.0 - det))
    l1 = max(0.0, tr / 2.0 + disc)
    l2 = max(0.0, tr / 2.0 - disc)
    # major-axis direction (east, north) of eigenvalue l1
    if abs(cen) > 1e-12 * max(1.0, tr):
        ve, vn = l1 - cnn, cen
    elif cee >= cnn:
        ve, vn = 1.0, 0.0
    else:
        ve, vn = 0.0, 1.0
    az = math.degrees(math.atan2(ve, vn)) % 180.0
    out = {'count': len(pts), 'center_east': me, 'center_north': mn,
           'covariance': [[cee, cen], [cen, cnn]], 'azimuth_deg': az,
           'eigenvalues': [l1, l2]}
    ue, un = math.sin(math.radians(az)), math.cos(math.radians(az))   # major axis unit
    for k in sigmas:
        a, b = k * math.sqrt(l1), k * math.sqrt(l2)
        inside = 0
        for e, n in pts:
            de, dn = e - me, n - mn
            x = de * ue + dn * un          # along the major axis
            y = -de * un + dn * ue         # along the minor axis
            r = (x / a) ** 2 if a > 0.0 else (0.0 if abs(x) < 1e-9 else math.inf)
            r += (y / b) ** 2 if b > 0.0 else (0.0 if abs(y) < 1e-9 else math.inf)
            inside += r <= 1.0
        out[f'{k}sigma'] = {'semi_major': a, 'semi_minor': b, 'inside': inside / len(pts)}
    return out


def ellipse_outline(ell, k, n=72):
    """Return n + 1 (east, north) points [m] of the k-sigma ellipse (closed)."""
    a = ell[f'{k}sigma']['semi_major']
    b = ell[f'{k}sigma']['semi_minor']
    az = math.radians(ell['azimuth_deg'])
    ue, un = math.sin(az), math.cos(az)
    out = []
    for i in range(n + 1):
        th = 2.0 * math.pi * i / n
        x, y = a * math.cos(th), b * math.sin(th)
        out.append((ell['center_east'] + x * ue - y * un, ell['center_north'] + x * un + y * ue))
    return out


def _f(row, k):
    v = row.get(k)
    return v if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def summarize(rows, result_names, canopy_roles=(None, None), avionics=None, body='vehicle',
              pad=None, faults=None):
    """
    Return the summary dict of campaign rows (typed dicts, see ``output.read_rows``).

    ``result_names``: the numeric result columns to describe; ``canopy_roles``: (apogee
    canopy, main canopy) names; ``avionics``: the AvionicsSpec (or None); ``pad``: (lat, lon)
    [deg] of the pad, reported for the map; ``faults``: the campaign's FaultPlan (or None),
    summarised per fault by :func:`fault_summary`.
    """
    ok = [r for r in rows if r.get('status') == 'ok']
    out = {'runs': len(rows),
           'status': {s: sum(1 for r in rows if r.get('status') == s)
                      for s in ('ok', 'not_landed', 'error')},
           'failed_runs': [{'index': r['index'], 'error': r.get('error', '')}
                           for r in rows if r.get('status') != 'ok'][:100],
           'pad': {'lat_deg': pad[0], 'lon_deg': pad[1]} if pad else None,
           'results': {}, 'landing_ellipses': {}, 'farthest_landing': None,
           'sigma_content_normal': {f'{k}sigma': 1.0 - math.exp(-k * k / 2.0)
                                    for k in SIGMAS}}
    modes = sorted({r['recovery'] for r in rows})
    for name in result_names:
        out['results'][name] = {m: describe([_f(r, name) for r in ok if r['recovery'] == m])
                                for m in modes}
    pe, pn = f'{body}_landing_east', f'{body}_landing_north'
    ell = {}
    for m in modes:
        pts = [(r[pe], r[pn]) for r in ok if r['recovery'] == m and _f(r, pe) is not None]
        ell[m] = ellipse(pts)
    out['landing_ellipses'][body] = ell
    far = max((r for r in ok if _f(r, f'{body}_landing_distance') is not None),
              key=lambda r: r[f'{body}_landing_distance'], default=None)
    if far is not None:
        p = f'{body}_landing_'
        out['farthest_landing'] = {
            'index': far['index'], 'recovery': far['recovery'], 'body': body,
            'distance': far[p + 'distance'], 'east': far[p + 'east'], 'north': far[p + 'north'],
            'lat_deg': far[p + 'lat_deg'], 'lon_deg': far[p + 'lon_deg']}
    if avionics is not None:
        drogue, main = canopy_roles
        flown = [r for r in ok if r['recovery'] != 'ballistic']
        av = {'runs': len(flown), 'apogee_canopy': drogue, 'main_canopy': main,
              'apogee_window': avionics.apogee_window,
              'drogue_on_time_fraction': _fraction(flown, 'avionics_drogue_on_time'),
              'drogue_fired_fraction': _fraction(
                  flown, None, lambda r: _f(r, f'{drogue}_deploy_time') is not None),
              'apogee_delay': describe([_f(r, 'avionics_apogee_delay') for r in flown]),
              'drogue_deploy_speed': describe([_f(r, f'{drogue}_deploy_speed') for r in flown]),
              'refused_commands': sum(_f(r, 'avionics_refused') or 0 for r in flown)}
        if main:
            av['main_deploy_height_agl'] = describe(
                [_f(r, f'{main}_deploy_height_agl') for r in flown])
            if avionics.main_band is not None:
                av['main_band'] = list(avionics.main_band)
                av['main_in_band_fraction'] = _fraction(flown, 'avionics_main_in_band')
        out['avionics'] = av
    if faults:
        out['faults'] = fault_summary(rows, faults, avionics, body)
    return out


def _ids(row, key):
    text = row.get(key) or ''
    return set(text.split(';')) if text else set()


def _figures(rows, avionics, body):
    """Return {runs, landing_speed_mean[, drogue_on_time_fraction, main_in_band_fraction]}."""
    speeds = [_f(r, f'{body}_landing_speed') for r in rows]
    speeds = [v for v in speeds if v is not None and math.isfinite(v)]
    out = {'runs': len(rows),
           'landing_speed_mean': math.fsum(speeds) / len(speeds) if speeds else None}
    if avionics is not None:
        out['drogue_on_time_fraction'] = _fraction(rows, 'avionics_drogue_on_time')
        if avionics.main_band is not None:
            out['main_in_band_fraction'] = _fraction(rows, 'avionics_main_in_band')
    return out


def fault_summary(rows, plan, avionics=None, body='vehicle'):
    """
    Return per fault id of ``plan``: how often it was drawn and fired, and its effect.

    Keys per id: ``target``, ``kind``, ``canopy``, ``probability``; ``drawn_runs`` (rows whose
    ``faults_drawn`` holds it, every status), ``drawn_fraction`` (of all rows),
    ``fired_runs`` (rows whose ``faults_fired`` holds it: its 'fault' event happened);
    ``with`` / ``without``: per recovery mode, over the 'ok' runs that drew / did not draw
    it, ``runs``, ``landing_speed_mean`` [m/s] and, with avionics in the loop and for the
    modes it flies (not 'ballistic'), ``drogue_on_time_fraction`` and
    ``main_in_band_fraction`` (when the campaign has a ``main_band``).
    """
    ok = [r for r in rows if r.get('status') == 'ok']
    modes = sorted({r['recovery'] for r in rows})
    out = {}
    for f in plan.faults:
        drew = [r for r in rows if f.id in _ids(r, 'faults_drawn')]
        entry = {'target': f.target, 'kind': f.kind, 'canopy': f.canopy or None,
                 'probability': f.probability, 'drawn_runs': len(drew),
                 'drawn_fraction': len(drew) / len(rows) if rows else None,
                 'fired_runs': sum(1 for r in rows if f.id in _ids(r, 'faults_fired')),
                 'with': {}, 'without': {}}
        for m in modes:
            av = avionics if m != 'ballistic' else None
            in_mode = [r for r in ok if r['recovery'] == m]
            entry['with'][m] = _figures(
                [r for r in in_mode if f.id in _ids(r, 'faults_drawn')], av, body)
            entry['without'][m] = _figures(
                [r for r in in_mode if f.id not in _ids(r, 'faults_drawn')], av, body)
        out[f.id] = entry
    return out


def _fraction(rows, key, pred=None):
    if not rows:
        return None
    if pred is None:
        return sum(1 for r in rows if r.get(key) is True) / len(rows)
    return sum(1 for r in rows if pred(r)) / len(rows)
