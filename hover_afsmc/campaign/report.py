"""The report of a campaign: distributions per controller, the claim's verdict, figures.

``campaign report DIR`` writes ``DIR/report/report.md`` and its PNG figures from the
batch files on disk (a partial campaign gives a partial report, and says so):

- per controller, the probability of staying within the band and of recovering, with
  Wilson 95 % intervals; percentiles of the settled error, the peak deviation, the effort
  and the recovery time;
- the same probabilities by mismatch level, by fault mode and by onset (during a
  reference transient or settled);
- p5-p95 envelopes over time, per fault mode, of roll and pitch and of the deviation from
  the healthy twin after the onset;
- the samples where the controllers differ most and the worst samples, with their
  parameters and the command that replays each;
- the verdict on the paper's claim that the method "does not need accurate system
  parameters", with the conditions it was measured under;
- provenance: commit, packages, BLAS, platform, the campaign file and its seed.

As every report: :func:`compute` makes its data, :func:`render` its Markdown and
:func:`figures` its images; :func:`write_report` does the three.
"""

from dataclasses import dataclass, field
import json
import math
import pathlib
import shlex
import warnings
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from hover_afsmc.analysis.tables import deg, header, interval, num, proportion, row
from hover_afsmc.analysis.tables import share
from hover_afsmc.campaign.reader import describe, read_campaign
from hover_afsmc.campaign.spec import Campaign
from hover_afsmc.campaign.store import BATCH_DIR, batch_meta, CAMPAIGN_COPY, PROVENANCE
from hover_afsmc.campaign.store import read_manifest, read_results, StoreError
from hover_afsmc.core.metrics import BAND, SETTLE_TIME
from hover_afsmc.core.reference import SquareWave

_Row = Mapping[str, Any]
LABELS = {'afsmc': 'AFSMC', 'lqr': 'LQR', 'lqi': 'LQI'}
COLOURS = {'afsmc': '#d62728', 'lqr': '#1f77b4', 'lqi': '#2ca02c'}
MODES = {'none': 'healthy', 'loe': 'loss of effectiveness', 'lip': 'lock-in-place'}
#: The claim this report judges, in the paper's words.
CLAIM = 'does not need accurate system parameters'
#: z of a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> Tuple[float, float, float]:
    """Return (k / n, low, high): the Wilson score interval of a proportion (NaN if n = 0)."""
    if n <= 0:
        return math.nan, math.nan, math.nan
    p = k / n
    den = 1.0 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n)) / den
    return p, max(0.0, mid - half), min(1.0, mid + half)


def percentiles(values: Sequence[float]) -> Tuple[float, float, float, float]:
    """Return p50, p95, p99 (order statistics) and the largest of the values (NaN if none)."""
    a = np.array([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    if not len(a):
        return math.nan, math.nan, math.nan, math.nan
    # No interpolation: a recovery time may be inf ("never"), and inf - inf is NaN.
    p50, p95, p99 = (float(np.percentile(a, q, method='inverted_cdf')) for q in (50, 95, 99))
    return p50, p95, p99, float(a.max())


def _count(rows: Sequence[_Row], key: str) -> Tuple[int, int]:
    vals = [r[key] for r in rows if r[key] is not None]
    return sum(bool(v) for v in vals), len(vals)


def load(out: str) -> Tuple[Campaign, List[Dict[str, Any]], Dict[str, Any]]:
    """Return the campaign, the rows on disk (no traces) and the provenance of ``out``.

    Raises
    ------
    StoreError
        ``out`` is not a campaign's output directory.

    """
    d = pathlib.Path(out)
    manifest = read_manifest(d)
    if manifest is None:
        raise StoreError(f'{d}: not a campaign output directory (no manifest.json)')
    path = pathlib.Path(manifest.campaign_file)
    camp: Optional[Campaign] = None
    if path.is_file():
        c = read_campaign(path)
        camp = c if c.sha256 == manifest.sha256 else None
    if camp is None:        # moved or changed since: the copy run (shipped scenarios resolve)
        camp = read_campaign(d / CAMPAIGN_COPY)
    prov = json.loads((d / PROVENANCE).read_text()) if (d / PROVENANCE).is_file() else {}
    return camp, read_results(d), prov


def _by_controller(rows: Sequence[_Row], camp: Campaign) -> Dict[str, List[_Row]]:
    return {c: [r for r in rows if r['controller'] == c] for c in camp.controllers}


def _is(key: str, value: Any) -> Callable[[_Row], bool]:
    return lambda r: bool(r[key] == value)


def _within(lo: float, hi: float) -> Callable[[_Row], bool]:
    return lambda r: bool(lo <= r['mismatch'] <= hi and (lo == 0.0 or r['mismatch'] > lo))


def _level_bins(camp: Campaign, rows: Sequence[_Row]
                ) -> List[Tuple[str, float, Callable[[_Row], bool]]]:
    """Return (label, upper level, predicate) of the mismatch bins, in increasing order."""
    q = camp.quantity('mismatch.level')
    if q is not None:
        levels = sorted(set(q.dist.values)) if q.dist.values else []
        if levels:
            return [(f'{100 * v:g} %', float(v), _is('mismatch.level', v)) for v in levels]
    if not any(qq.space == 'mismatch' for qq in camp.quantities):
        return []
    top = max((r['mismatch'] for r in rows), default=0.0)
    edges = [0.0] + [e for e in (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0) if e < top] + [top]
    return [(f'{100 * lo:g}-{100 * hi:.3g} %', hi, _within(lo, hi))
            for lo, hi in zip(edges[:-1], edges[1:])]


def verdict(camp: Campaign, rows: Sequence[_Row], threshold: float = 0.9,
            subject: str = 'afsmc') -> Dict[str, Any]:
    """Judge the claim on the rows: where the subject keeps tracking under mismatch.

    Per mismatch bin, the subject passes when the Wilson 95 % lower bounds of both
    P(within band) of the healthy twins (it tracks without accurate parameters) and
    P(recovered) of the faulty runs (it repairs itself without them; P(within band) of the
    healthy samples in a campaign without faults) are at least ``threshold``.  The claim
    holds up to the largest level below which every bin passes.  P(within band) with the
    fault is reported beside: it is bounded by the faults themselves (a stuck rotor that
    no controller holds within the band), at every level alike.

    Returns
    -------
    dict
        ``verdict`` (supported, supported up to X, not supported, not testable here),
        ``text`` (one paragraph), ``bins`` (per bin: label, n, the two lower bounds and
        the other controllers' the same).

    """
    bins = _level_bins(camp, rows)
    if subject not in camp.controllers or not bins:
        return {'verdict': 'not testable here', 'bins': [],
                'text': f'The campaign varies no mismatch, or does not run {subject}: the '
                        f'claim that the method "{CLAIM}" needs the plant to differ from '
                        'the model the controller works with.'}
    table = []
    for label, hi, pred in bins:
        if not any(pred(r) for r in rows if r['controller'] == subject):
            continue                 # no sample there (yet): neither a pass nor a fail
        entry: Dict[str, Any] = {'label': label, 'level': hi}
        for c in camp.controllers:
            sel = [r for r in rows if r['controller'] == c and pred(r)]
            k, n = _count(sel, 'tracks')
            kh, nh = _count(sel, 'healthy_tracks')
            kr, nr = _count(sel, 'recovered')
            entry[c] = {'n': n, 'tracks': wilson(k, n), 'healthy': wilson(kh, nh),
                        'recovered': wilson(kr, nr), 'k': (k, kh, kr), 'ns': (n, nh, nr)}
        table.append(entry)
    for entry in table:
        entry['pass'] = _passes(entry[subject], threshold)
    if not table:
        return {'verdict': 'not testable here', 'bins': [], 'threshold': threshold,
                'text': f'no run of {subject} on disk yet'}
    ok_until: Optional[float] = None
    for e in table:
        if not e['pass']:
            break
        ok_until = e['level']
    name = LABELS.get(subject, subject)
    faults = sorted({r['fault_mode'] for r in rows})
    cond = (f'on {camp.base.name} ({camp.base.sim.duration:g} s), faults: '
            f'{", ".join(MODES.get(f, f) for f in faults)}; mismatch in '
            f'{", ".join(q.name for q in camp.quantities if q.space == "mismatch")}; '
            f'a level passes when the Wilson 95 % lower bounds of P(within band) of the '
            f'healthy twins and of P(recovered) from the fault are both >= '
            f'{100 * threshold:g} %')

    def why(e: Mapping[str, Any]) -> str:
        s = e[subject]
        key, what = _criterion(s)
        nums = (f'{what} {interval(*s[key])}, healthy twin within band '
                f'{interval(*s["healthy"])}, {s["n"]} runs')
        if s[key][0] >= threshold and s['healthy'][0] >= threshold:
            return f'too few runs to show it at {e["label"]} ({nums})'
        return f'it breaks at {e["label"]} ({nums})'

    if ok_until is None:
        v = 'not supported'
        first = table[0][subject]
        key, _ = _criterion(first)
        if first[key][0] >= threshold and first['healthy'][0] >= threshold:
            v = 'not testable here'
        text = f'{name} at the smallest mismatch sampled: {why(table[0])}; {cond}.'
    elif ok_until == table[-1]['level']:
        v = 'supported'
        text = (f'{name} tracks (healthy) and recovers from the fault at every mismatch '
                f'level sampled, up to {table[-1]["label"]}; {cond}.')
    else:
        nxt = next(e for e in table if not e['pass'])
        v = f'supported up to {100 * ok_until:g} %'
        text = (f'{name} tracks (healthy) and recovers from the fault for mismatch up to '
                f'{100 * ok_until:g} %; {why(nxt)}; {cond}.')
    lo, hi = table[0][subject], table[-1][subject]
    if len(table) > 1 and lo['ns'][2] > 0:
        text += (f' With the fault, P(within band) goes from {100 * lo["tracks"][0]:.0f} % at '
                 f'{table[0]["label"]} to {100 * hi["tracks"][0]:.0f} % at '
                 f'{table[-1]["label"]} (not judged: bounded by the faults at every level); '
                 f'P(diverged) {_pct(rows, subject, "diverged")}.')
    others = [c for c in camp.controllers if c != subject]
    for c in others:
        passes = [_passes(e[c], threshold) for e in table]
        where = ('at every level' if all(passes) else 'at no level' if not any(passes)
                 else 'at ' + ', '.join(e['label'] for e, p in zip(table, passes) if p))
        text += f' By the same test the {LABELS.get(c, c)} passes {where}.'
    return {'verdict': v, 'text': text, 'bins': table, 'threshold': threshold}


def _pct(rows: Sequence[_Row], controller: str, key: str) -> str:
    return share(*_count([r for r in rows if r['controller'] == controller], key))


def _criterion(s: Mapping[str, Any]) -> Tuple[str, str]:
    """Return the key and the name of what a bin's runs are judged by besides the twins."""
    return ('recovered', 'P(recovered)') if s['ns'][2] > 0 else ('tracks', 'P(within band)')


def _passes(s: Mapping[str, Any], threshold: float) -> bool:
    key, _ = _criterion(s)
    return bool(s['n'] > 0 and s[key][1] >= threshold and s['healthy'][1] >= threshold)


def replay_command(camp: Campaign, index: int, controller: str) -> str:
    """Return the ``simulate`` command that replays one run of the campaign."""
    return (f'simulate --campaign {shlex.quote(camp.path)} --sample {index} --controller '
            f'{controller} --out sample-{index}-{controller}.csv')


def _params(camp: Campaign, r: _Row) -> str:
    parts = []
    for q in camp.quantities:
        if q.space == 'fault':
            continue                 # the fault as it was run, below
        v = r.get(q.name)
        parts.append(f'{q.name} {v:.4g}' if isinstance(v, float) else f'{q.name} {v}')
    if r['fault_mode'] != 'none':
        size = r['fault_size']
        parts.append(f'fault u{r["fault_actuator"]} {r["fault_mode"]} '
                     f'{"hold" if math.isnan(size) else f"{size:.3g}"} at {r["fault_at"]:.2f} s'
                     f'{" (transient)" if r["onset_in_transient"] else ""}')
    return '; '.join(parts)


def _settled_key(r: _Row) -> float:
    return math.inf if r['diverged'] else r['settled_rms']


def differences(camp: Campaign, rows: Sequence[_Row], a: str, b: str, top: int = 5
                ) -> List[Tuple[float, _Row, _Row]]:
    """Return the samples where ``a`` and ``b`` differ most in settled error (b - a), both ways."""
    by = {(r['index'], r['controller']): r for r in rows}
    pairs = []
    for (i, c), ra in by.items():
        if c != a or (i, b) not in by:
            continue
        rb = by[(i, b)]
        xa, xb = _settled_key(ra), _settled_key(rb)
        if math.isinf(xa) and math.isinf(xb):
            continue
        d = xb - xa
        pairs.append((d, ra, rb))
    pairs.sort(key=lambda p: p[0])
    worst_b = pairs[::-1][:top]
    worst_a = [p for p in pairs[:top] if p[0] < 0 and p not in worst_b]
    return worst_b + worst_a


def _figure_by_level(v: Mapping[str, Any], camp: Campaign, path: pathlib.Path) -> None:
    from hover_afsmc.analysis.plots import plt  # heavy: matplotlib only for the figures
    bins = v['bins']
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    x = np.arange(len(bins))
    for j, (key, title) in enumerate((('tracks', 'P(within band)'),
                                      ('recovered', 'P(recovered)'))):
        ax = axes[j]
        for i, c in enumerate(camp.controllers):
            p = np.array([e[c][key][0] for e in bins])
            lo = np.array([e[c][key][1] for e in bins])
            hi = np.array([e[c][key][2] for e in bins])
            off = (i - (len(camp.controllers) - 1) / 2) * 0.08
            err = np.clip([100 * (p - lo), 100 * (hi - p)], 0.0, None)    # rounding at 0, 1
            ax.errorbar(x + off, 100 * p, yerr=err, fmt='o-',
                        capsize=3, color=COLOURS.get(c), label=LABELS.get(c, c))
        ax.set_xticks(x, [e['label'] for e in bins], rotation=30, fontsize=8)
        ax.set_xlabel('mismatch (relative error, largest parameter)')
        ax.set_title(title + ' with Wilson 95 % intervals', fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel('%')
    axes[0].axhline(100 * v['threshold'], color='grey', ls=':', lw=1)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _figure_cdf(camp: Campaign, rows: Sequence[_Row], path: pathlib.Path) -> None:
    from hover_afsmc.analysis.plots import plt  # heavy: matplotlib only for the figures
    fig, ax = plt.subplots(figsize=(7, 4))
    for c, sel in _by_controller(rows, camp).items():
        vals = np.sort([math.degrees(r['settled_rms']) for r in sel if not r['diverged']])
        if not len(vals):
            continue
        y = np.arange(1, len(vals) + 1) / len(sel)
        ax.step(np.maximum(vals, 1e-6), 100 * y, where='post', color=COLOURS.get(c),
                label=LABELS.get(c, c))
    ax.axvline(math.degrees(BAND), color='grey', ls=':', lw=1, label='band (0.1 deg)')
    ax.set_xscale('log')
    ax.set_xlabel('settled RMS error after the onset, worst axis (deg)')
    ax.set_ylabel('% of runs at or below')
    ax.grid(alpha=0.3, which='both')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _envelopes(camp: Campaign, traced: Sequence[_Row], out: pathlib.Path) -> List[str]:
    """Write the p5-p95 envelopes per fault mode; return the image names."""
    from hover_afsmc.analysis.plots import plt  # heavy: matplotlib only for the figures
    names: List[str] = []
    dt = camp.trace_dt
    wave = SquareWave(camp.base.reference)
    for mode in ('none', 'loe', 'lip'):
        sel = [r for r in traced if r['fault_mode'] == mode and r['trace_phi'] is not None]
        if not sel:
            continue
        n_tr = len(sel[0]['trace_phi'])
        t = np.arange(n_tr) * dt
        ref = np.degrees(np.array([wave.position(tk) for tk in t]))
        fig, axes = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
        for i, (key, axis) in enumerate((('trace_phi', 'roll'), ('trace_theta', 'pitch'))):
            ax = axes[i]
            ax.plot(t, ref[:, i], 'k--', lw=0.9, label='reference')
            for c in camp.controllers:
                a = np.array([r[key] for r in sel if r['controller'] == c], dtype=float)
                if not len(a):
                    continue
                a = np.degrees(a)
                with warnings.catch_warnings():      # after a divergence: no data
                    warnings.simplefilter('ignore', RuntimeWarning)
                    lo, med, hi = np.nanpercentile(a, [5, 50, 95], axis=0)
                ax.fill_between(t, lo, hi, color=COLOURS.get(c), alpha=0.25, lw=0)
                ax.plot(t, med, color=COLOURS.get(c), lw=0.9,
                        label=f'{LABELS.get(c, c)} median, p5-p95 ({len(a)} runs)')
            ax.set_ylabel(f'{axis} (deg)')
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7, loc='upper right')
        axes[-1].set_xlabel('time (s)')
        fig.suptitle(f'{camp.name}: {MODES[mode]}, envelopes over the traced samples'
                     + ('' if mode == 'none' else ' (onsets vary)'), fontsize=10)
        fig.tight_layout()
        name = f'envelope_{mode}.png'
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
        if mode == 'none':
            continue
        # The deviation from the healthy twin, aligned on each run's onset.
        span = int(round(min(10.0, camp.base.sim.duration) / dt))
        fig, ax = plt.subplots(figsize=(9, 3.8))
        ts = np.arange(span) * dt
        for c in camp.controllers:
            rs = [r for r in sel if r['controller'] == c and r['trace_dev'] is not None]
            a = np.full((len(rs), span), np.nan)
            for j, r in enumerate(rs):
                k0 = int(math.ceil(r['fault_at'] / dt - 1e-9))
                d = np.array(r['trace_dev'][k0:k0 + span], dtype=float)
                a[j, :len(d)] = d
            if not len(rs):
                continue
            a = np.degrees(np.maximum(a, 1e-9))
            with warnings.catch_warnings():          # points past the end of every run
                warnings.simplefilter('ignore', RuntimeWarning)
                lo, med, hi = np.nanpercentile(a, [5, 50, 95], axis=0)
            ax.fill_between(ts, lo, hi, color=COLOURS.get(c), alpha=0.25, lw=0)
            ax.plot(ts, med, color=COLOURS.get(c), lw=0.9,
                    label=f'{LABELS.get(c, c)} median, p5-p95 ({len(rs)} runs)')
        ax.axhline(math.degrees(BAND), color='grey', ls=':', lw=1, label='band')
        ax.set_yscale('log')
        ax.set_xlabel('time after the onset (s)')
        ax.set_ylabel('deviation from the healthy twin (deg)')
        ax.set_title(f'{camp.name}: {MODES[mode]}, deviation after the onset', fontsize=10)
        ax.grid(alpha=0.3, which='both')
        ax.legend(fontsize=7)
        fig.tight_layout()
        name = f'deviation_{mode}.png'
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    return names


#: The percentiles of the report: (key of a row, label, unit: deg or the command's).
PERCENTILES = (('settled_rms', 'settled RMS error', 'deg'),
               ('settled_peak', 'settled peak error', 'deg'),
               ('dev_peak', 'peak deviation', 'deg'),
               ('effort_rms', 'effort ({unit} RMS)', ''),
               ('force_peak', 'peak command ({unit})', ''),
               ('recovery', 'recovery time (s)', ''))
#: What the probabilities count: within band, recovered, healthy twin within band, diverged.
COUNTS = ('tracks', 'recovered', 'healthy_tracks', 'diverged')


@dataclass
class CampaignReport:
    """What a campaign's report says, computed from its results on disk (:func:`compute`).

    Attributes
    ----------
    camp : Campaign
    out : path
        The campaign's output directory.
    batches, batch_size : int
        Of the manifest.
    rows : list of dict
        Every run on disk, without traces.
    provenance : dict
    verdict : dict, optional
        :func:`verdict` (None without a run on disk).
    runs : dict
        controller -> its runs on disk.
    counts : dict
        controller -> {one of :data:`COUNTS`: (k, n)}.
    percentiles : dict
        controller -> [(key, p50, p95, p99, worst)] over the runs that did not diverge,
        the keys of :data:`PERCENTILES` with a value.
    groups : list of tuple
        (label, controller -> ((k, n) within band, (k, n) recovered)) by fault mode and
        onset.
    differences : list of tuple
        :func:`differences` of the first two controllers.
    worst : dict
        controller -> its five runs of largest settled error (diverged first).
    traced : list of dict
        The traced runs (with traces), for the envelopes.
    computed_by : list of str
        One line per worker environment that computed the batches.

    """

    camp: Campaign
    out: pathlib.Path
    batches: int
    batch_size: int
    rows: List[Dict[str, Any]]
    provenance: Dict[str, Any]
    verdict: Optional[Dict[str, Any]] = None
    runs: Dict[str, int] = field(default_factory=dict)
    counts: Dict[str, Dict[str, Tuple[int, int]]] = field(default_factory=dict)
    percentiles: Dict[str, List[Tuple[str, float, float, float, float]]] = field(
        default_factory=dict)
    groups: List[Tuple[str, Dict[str, Tuple[Tuple[int, int], Tuple[int, int]]]]] = field(
        default_factory=list)
    differences: List[Tuple[float, _Row, _Row]] = field(default_factory=list)
    worst: Dict[str, List[_Row]] = field(default_factory=dict)
    traced: List[Dict[str, Any]] = field(default_factory=list)
    computed_by: List[str] = field(default_factory=list)

    @property
    def samples(self) -> int:
        """Return how many samples have runs on disk."""
        return len({r['index'] for r in self.rows})


def compute(out: str, threshold: float = 0.9) -> CampaignReport:
    """Return the report's data from the results in ``out`` (StoreError if none there)."""
    camp, rows, prov = load(out)
    d = pathlib.Path(out)
    manifest = read_manifest(d)
    assert manifest is not None
    res = CampaignReport(camp, d, manifest.batches, manifest.batch_size, rows, prov)
    if not rows:
        return res
    res.verdict = verdict(camp, rows, threshold)
    by_c = _by_controller(rows, camp)
    for c, sel in by_c.items():
        res.runs[c] = len(sel)
        res.counts[c] = {key: _count(sel, key) for key in COUNTS}
        res.percentiles[c] = []
        for key, _, _ in PERCENTILES:
            ps = percentiles([r[key] for r in sel if not r['diverged']])
            if not all(math.isnan(p) for p in ps):
                res.percentiles[c].append((key,) + ps)
    modes = sorted({r['fault_mode'] for r in rows})
    groups: List[Tuple[str, Callable[[_Row], bool]]] = [
        (MODES.get(m, m), _is('fault_mode', m)) for m in modes]
    if any(m != 'none' for m in modes):
        groups += [('onset during a transient', lambda r: bool(r['onset_in_transient'])),
                   ('onset settled', lambda r: r['fault_mode'] != 'none'
                    and not r['onset_in_transient'])]
    for label, pred in groups:
        sel_c = {c: [r for r in sel if pred(r)] for c, sel in by_c.items()}
        res.groups.append((label, {c: (_count(s, 'tracks'), _count(s, 'recovered'))
                                   for c, s in sel_c.items()}))
    if len(camp.controllers) >= 2:
        res.differences = differences(camp, rows, camp.controllers[0], camp.controllers[1])
    res.worst = {c: sorted(sel, key=_settled_key, reverse=True)[:5] for c, sel in by_c.items()}
    res.traced = [r for r in read_results(d, traces=True) if r['trace_phi'] is not None]
    res.computed_by = _computed_by(d)
    return res


def figures(res: CampaignReport, out: pathlib.Path) -> List[str]:
    """Write the report's figures into ``out``; return their names, in the report's order."""
    if not res.rows:
        return []
    images: List[str] = []
    assert res.verdict is not None
    if res.verdict['bins']:
        _figure_by_level(res.verdict, res.camp, out / 'by_mismatch.png')
        images.append('by_mismatch.png')
    _figure_cdf(res.camp, res.rows, out / 'settled_cdf.png')
    images.append('settled_cdf.png')
    return images + _envelopes(res.camp, res.traced, out)


def _fmt_p(counts: Tuple[int, int]) -> str:
    return proportion(*counts, *wilson(*counts))


def render(res: CampaignReport, images: Sequence[str]) -> str:
    """Return the report's Markdown; ``images``: the names :func:`figures` wrote."""
    camp, rows = res.camp, res.rows
    lines = [f'# Campaign {camp.name}', '']
    if camp.description:
        lines += [camp.description, '']
    done_batches = len({r['batch'] for r in rows})
    lines += [f'- campaign file: `{camp.path}` (sha256 `{camp.sha256[:16]}`), seed '
              f'**{camp.seed}**',
              f'- results: {res.samples} of {camp.size} samples ({done_batches} of '
              f'{res.batches} batches of {res.batch_size}), {len(rows)} runs'
              + ('' if res.samples == camp.size else ' **(partial: the campaign has not '
                                                     'finished; run it again to resume)**')]
    lines += [f'- {line}' for line in _describe(camp)]
    lines += ['- a healthy twin (the same sample without its fault) runs beside each faulty '
              'run; the deviation and the recovery are measured against it', '']
    if res.verdict is None:
        lines += ['No batch is on disk yet.']
        return '\n'.join(lines) + '\n'
    unit = 'V' if camp.base.rig.hardware else 'N'
    v = res.verdict
    names = [LABELS.get(c, c) for c in camp.controllers]
    lines += [f'## Verdict: "{CLAIM}"', '', f'**{v["verdict"]}.** {v["text"]}', '']
    if v['bins']:
        lines += header(['mismatch'] + [f'{n} {what}' for n in names for what in (
            'within band', 'healthy twin within band', 'recovered')] + ['passes'])
        for e in v['bins']:
            cells = []
            for c in camp.controllers:
                k, kh, kr = e[c]['k']
                n, nh, nr = e[c]['ns']
                cells += [_fmt_p((k, n)), _fmt_p((kh, nh)), _fmt_p((kr, nr))]
            lines.append(row([e['label']] + cells + ['yes' if e['pass'] else 'no']))
        lines += ['', '![P by mismatch](by_mismatch.png)', '']
    lines += ['## Per controller', '',
              'Within band: the settled RMS error after the onset (the whole run without a '
              'fault; 1 s after each reference step left out), worst axis, below '
              f'{math.degrees(BAND):g} deg, the claims\' "keeps tracking".  Recovered: the '
              'deviation from the healthy twin back inside the band for good before the end '
              'of the run.  Intervals: Wilson 95 %.', '']
    lines += header(['controller', 'runs', 'within band', 'recovered',
                     'healthy twin within band', 'diverged'])
    for c, counts in res.counts.items():
        lines.append(row([LABELS.get(c, c), res.runs[c]]
                         + [_fmt_p(counts[key]) for key in COUNTS]))
    lines += ['', 'Percentiles over the runs that did not diverge (angles in deg, the effort '
                  f'as the RMS of the command in {unit}, the recovery in s):', '']
    lines += header(['controller', 'metric', 'p50', 'p95', 'p99', 'worst'])
    labels = {key: (label.format(unit=unit), u) for key, label, u in PERCENTILES}
    for c, entries in res.percentiles.items():
        for key, *ps in entries:
            label, u = labels[key]
            lines.append(row([LABELS.get(c, c), label]
                             + [deg(p) if u == 'deg' else num(p) for p in ps]))
    lines += ['', '![settled error CDF](settled_cdf.png)', '']
    lines += ['## By fault and by onset', '',
              f'An onset "during a transient" falls within {SETTLE_TIME:g} s after a reference '
              'step.', '']
    lines += header(['runs'] + [f'{n} {what}' for n in names
                                for what in ('within band', 'recovered')])
    for label, per in res.groups:
        lines.append(row([label] + [_fmt_p(k) for c in camp.controllers for k in per[c]]))
    lines += ['']
    env = [n for n in images if n not in ('by_mismatch.png', 'settled_cdf.png')]
    if env:
        lines += ['## Envelopes', '',
                  f'p5-p95 over the first {camp.traces} samples (the traced ones), every '
                  f'{camp.trace_dt:g} s.', '']
        lines += [f'![{n}]({n})' for n in env] + ['']
    if len(camp.controllers) >= 2:
        a, b = camp.controllers[0], camp.controllers[1]
        la, lb = LABELS.get(a, a), LABELS.get(b, b)
        lines += [f'## Where {la} and {lb} differ most', '',
                  f'By settled RMS error ({lb} minus {la}; deg; "diverged" counts as the '
                  'largest).', '']
        lines += header(['sample', la, lb, 'difference', 'parameters', 'replay'])
        for diff, ra, rb in res.differences:
            lines.append(row([ra['index'], _settled(ra), _settled(rb),
                              'inf' if math.isinf(diff) else deg(diff), _params(camp, ra),
                              f'`{replay_command(camp, ra["index"], a)}`, `--controller {b}`']))
        lines.append('')
    lines += ['## Worst samples', '', 'By settled RMS error (diverged first), per controller.',
              '']
    lines += header(['controller', 'sample', 'settled RMS', 'peak deviation', 'recovery',
                     'parameters', 'replay'])
    for c, worst in res.worst.items():
        for r in worst:
            lines.append(row([LABELS.get(c, c), r['index'], _settled(r), deg(r['dev_peak']),
                              num(r['recovery']), _params(camp, r),
                              f'`{replay_command(camp, r["index"], c)}`']))
    lines += ['', '## Provenance', '']
    lines += _provenance(res.provenance)
    lines += res.computed_by
    lines += ['', 'The campaign file:', '', '```yaml', camp.text.rstrip(), '```', '']
    return '\n'.join(lines) + '\n'


def write_report(out: str, threshold: float = 0.9) -> pathlib.Path:
    """Write ``out/report/report.md`` and its figures; return the report's path."""
    res = compute(out, threshold)
    rep = res.out / 'report'
    rep.mkdir(exist_ok=True)
    text = render(res, figures(res, rep))
    path = rep / 'report.md'
    path.write_text(text)
    return path


def _computed_by(out: pathlib.Path) -> List[str]:
    """Return a line per distinct worker environment that computed the batches on disk."""
    envs: Dict[str, List[Any]] = {}
    for p in sorted((out / BATCH_DIR).glob('batch-*.parquet')):
        meta = batch_meta(p)
        who = meta.get('computed_by', {})
        blas = who.get('blas', {}).get('blas', {})
        pk = who.get('packages', {})
        key = (f'commit `{meta.get("commit") or "?"}`, numpy {pk.get("numpy", "?")}, '
               f'BLAS {blas.get("name", "?")} {blas.get("version", "")}, Python '
               f'{who.get("python", "?")}, {who.get("platform", "?")}')
        envs.setdefault(key, []).append(who.get('host', '?'))
    return [f'- {len(v)} batches computed on {", ".join(sorted(set(v)))}: {k}'
            for k, v in envs.items()]


def _settled(r: _Row) -> str:
    return 'diverged' if r['diverged'] else deg(r['settled_rms'])


def _describe(camp: Campaign) -> List[str]:
    return describe(camp)


def _provenance(prov: Mapping[str, Any]) -> List[str]:
    if not prov:
        return ['(no provenance.json)']
    pk = prov.get('packages', {})
    blas = prov.get('blas', {}).get('blas', {})
    plat = prov.get('platform', {})
    return [f'- commit `{prov.get("commit") or "unknown"}`'
            + (' (with uncommitted changes)' if prov.get('dirty') else ''),
            '- packages: ' + ', '.join(f'{k} {v}' for k, v in pk.items() if v),
            f'- numpy BLAS: {blas.get("name", "?")} {blas.get("version", "")}'
            + (f' ({blas["openblas configuration"]})' if 'openblas configuration' in blas
               else ''),
            f'- platform: {plat.get("system", "?")}, {plat.get("cpus", "?")} cores, Python '
            f'{plat.get("python", "?")}',
            f'- seed {prov.get("campaign", {}).get("seed")}; started '
            f'{prov.get("created", "?")}']
