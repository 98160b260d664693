"""The comparison of runs as one Markdown report: verdicts, matrix, linear analysis, figures.

Order: the verdict of each claim of the paper and the conditions under which it flips;
the claims on the bench (both rigs side by side, the hardware settings and what each
does); the interpretation matrix; the linear analysis with the phase margins on the
bench; the sensitivity of the verdicts (motor lag, rate filter, settle window and band)
and the perturbation checks; the fair baselines and the input limit; the figures; the
metrics of the recorded runs; what made the report.  The recorded runs (bags) give the
verdicts where they cover a claim's scenario; the parts that need many runs come from the
offline simulator, which computes what the lockstep graph computes, through a cache keyed
by the code and configuration (:mod:`hover_afsmc.analysis.cache`).
"""

from dataclasses import dataclass
import math
import pathlib
from typing import Any, Callable, Dict, List, Optional, Protocol, Sequence, Tuple, Union

from hover_afsmc.analysis import any_controller as anyc
from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis import rig_report, rigs
from hover_afsmc.analysis.cache import Cache, Job
from hover_afsmc.analysis.claims import Claim, CLAIMS, ENCODER_COUNT, fmt_recovery, judge
from hover_afsmc.analysis.claims import SUPPORTED, SYMBOL, Verdict
from hover_afsmc.analysis.linear_table import all_margins, lag_margin_markdown, linear_rows
from hover_afsmc.analysis.linear_table import markdown as linear_markdown, proof_markdown
from hover_afsmc.analysis.linear_table import proof_rows, rate_margin_markdown, seed_margins
from hover_afsmc.analysis.provenance import markdown as provenance_markdown, provenance
from hover_afsmc.analysis.plots import attitude_figure, forces_figure, peak_forces_figure
from hover_afsmc.analysis.tables import deg, header, markdown_table, row, run_cell, write_csv
from hover_afsmc.core._types import StrPath
from hover_afsmc.core.controllers import available_controllers, PAPER_PAIR
from hover_afsmc.core.metrics import BAND, run_metrics, SETTLE_TIME
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.runconfig import resolve
from hover_afsmc.core.scenario import Scenario
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate, Trajectory

FIGURE_OF = {'normal': 5, 'yaw_step': 5, 'loe_u2': 6, 'lip_u2': 7, 'lip_u2_hold': 7,
             'lip_u2_limited': 7, 'loe_u1': 8}
ORDER = ('normal', 'yaw_step', 'loe_u2', 'lip_u2', 'lip_u2_hold', 'loe_u1', 'lip_u2_limited')
SCENARIO_LABELS = {'normal': 'normal', 'yaw_step': 'yaw_step'}

#: A metrics row (:func:`~hover_afsmc.core.metrics.run_metrics`).
_Row = Dict[str, Any]


class RunLike(Protocol):
    """What the report needs of a run: a :class:`~hover_afsmc.analysis.bags.RecordedRun`."""

    scenario: str
    controller: str
    trajectory: Trajectory
    fault_time: Optional[float]


def _scenario(name: str) -> Optional[Scenario]:
    try:
        return load_scenario(name)
    except Exception:   # noqa: B902 - a user's scenario file may be gone
        return None


def run_scenario(run: RunLike) -> Optional[Scenario]:
    """Return the configuration a run was made with.

    A recorded run carries every parameter of every node in its bag's run context: its
    scenario is resolved again from them (the rig, the plant and the designs as they
    ran).  Otherwise, or if that fails, the shipped scenario of that name.
    """
    params = (getattr(run, 'context', None) or {}).get('parameters')
    if isinstance(params, dict) and params:
        recorded = {f'/**/{n}': {'ros__parameters': v} for n, v in params.items()}
        try:
            return resolve(None, [recorded]).scenario
        except Exception:   # noqa: B902 - a bag of another version: the shipped one
            pass
    return _scenario(run.scenario)


def bag_rows(runs: Sequence[RunLike], offline: bool = True) -> List[_Row]:
    """Metrics rows of recorded runs; a faulty run is compared with its healthy twin.

    The twin is the same controller's recorded ``normal`` run when there is one on the
    same configuration (plant, reference, rig, designs), else the healthy version of the
    run's own configuration (:func:`run_scenario`) simulated offline; with ``offline``
    off and no recorded twin, the run has no deviation metrics.  ``rig`` is the run's rig
    and ``full`` tells whether it is as long as the shipped scenario (a claim's test).
    """
    confs = {id(r): run_scenario(r) for r in runs}
    healthy = {r.controller: r for r in runs if r.scenario == 'normal'}
    rows: List[_Row] = []
    for r in runs:
        sc, shipped = confs[id(r)], _scenario(r.scenario)
        edges = SquareWave(sc.reference).edges(float(r.trajectory.t[-1])) if sc else []
        twin: Optional[Trajectory] = None
        if r.fault_time is not None and sc is not None:
            rec = healthy.get(r.controller)
            h = confs.get(id(rec)) if rec is not None else None
            if rec is not None and h is not None and _same_but_faults(sc, h):
                twin = rec.trajectory
            elif offline and r.controller in available_controllers():
                twin = simulate(sc.healthy(), r.controller)
        m = run_metrics(r.trajectory, twin, r.fault_time, edges)
        m['scenario'] = r.scenario
        m['rig'] = sc.rig.rig if sc is not None else 'ideal'
        m['resolution'] = sc.rig.angle_step if sc is not None and sc.rig.hardware else 0.0
        m['full'] = shipped is not None and len(r.trajectory.t) >= shipped.sim.steps
        rows.append(m)
    return rows


def _same_but_faults(a: Scenario, b: Scenario) -> bool:
    """Tell whether two configurations differ in nothing a healthy twin depends on."""
    return (a.plant == b.plant and a.reference == b.reference and a.rig == b.rig
            and a.sim.dt == b.sim.dt and a.models == b.models and a.rig_models == b.rig_models
            and (a.afsmc, a.lqr, a.lqi) == (b.afsmc, b.lqr, b.lqi))


def main_verdicts(rows: Sequence[_Row], result: Optional[mx.MatrixResult],
                  label: str = 'bags') -> List[Verdict]:
    """Judge each claim on the runs given, or on the matrix where they lack its scenario.

    Full-length runs of both controllers on the ideal rig decide (their source is
    ``label``: ``bags``, or ``offline runs``); otherwise the matrix's runs of the default
    reading (R1) at the scenario file's fault size.  Runs on the hardware rig are judged
    by :func:`bench_verdicts`.
    """
    by = {(r['scenario'], r['controller']): r for r in rows
          if r.get('full') and r.get('rig', 'ideal') == 'ideal'}
    out: List[Verdict] = []
    r1 = mx.READINGS[0]
    for claim in CLAIMS:
        a, q = by.get((claim.scenario, 'afsmc')), by.get((claim.scenario, 'lqr'))
        if a and q:
            v = judge(claim, a, q)
            v.source = label
        elif result is not None:
            v = result.verdict(claim, r1, mx.default_variant(claim.scenario))
            v.source = 'offline'
        else:
            v = judge(claim, None, None)
        out.append(v)
    return out


def bench_verdicts(rows: Sequence[_Row], label: str = 'bags') -> List[Verdict]:
    """Judge each claim on the given full-length runs of the hardware rig, if any.

    With one encoder count of resolution (:func:`~hover_afsmc.analysis.claims.judge`);
    the baseline is the LQR of the runs, in whatever reading they ran it.
    """
    by = {(r['scenario'], r['controller']): r for r in rows
          if r.get('full') and r.get('rig') == 'hardware'}
    out: List[Verdict] = []
    for claim in CLAIMS:
        a, q = by.get((claim.scenario, 'afsmc')), by.get((claim.scenario, 'lqr'))
        if a and q:
            v = judge(claim, a, q, resolution=float(a.get('resolution', ENCODER_COUNT)))
            v.source = f'{label}, hardware rig'
            out.append(v)
    return out


def flip_conditions(claim: Claim, verdict: Verdict, result: Optional[mx.MatrixResult]) -> str:
    """Where the verdict differs: fault sizes (R1), other readings, the fair baselines."""
    if result is None:
        return ''
    r1 = mx.READINGS[0]
    own = mx.default_variant(claim.scenario)
    flips: Dict[str, List[str]] = {}

    def add(text: str, v: Verdict) -> None:
        flips.setdefault(v.verdict, []).append(text)

    variants = mx.claim_variants(claim)
    if len(variants) > 1:
        sym = 'ū₂' if claim.scenario.startswith('lip') else 'λ'
        unit = ' N' if sym == 'ū₂' else ''
        changed: Dict[str, List[str]] = {}
        for var in variants:
            v = result.verdict(claim, r1, var)
            if v.verdict != verdict.verdict:
                changed.setdefault(v.verdict, []).append(var.short())
        for kind, vals in changed.items():
            flips.setdefault(kind, []).append(f'{sym} = {", ".join(vals)}{unit}')
    for reading in mx.READINGS[1:]:
        v = result.verdict(claim, reading, own)
        if v.verdict != verdict.verdict:
            add(reading.key, v)
    for base in (mx.LQR_PLANT, mx.LQI):
        v = result.verdict(claim, ('paper', mx.AFSMC, base), own)
        if v.verdict != verdict.verdict:
            add(f'against the {base.label}', v)
    parts = [f'**{kind}** with {"; ".join(items)}' for kind, items in flips.items()]
    text = '; '.join(parts) if parts else 'holds under every fault size, reading and baseline'
    if claim.key == 'fig5_yaw':
        text = ("not testable with the paper's 0° yaw reference (normal: ψ ≡ 0 for both); "
                + text)
    return text


def verdict_table(verdicts: Sequence[Verdict]) -> str:
    """Format the verdicts as the first table of the report."""
    lines = header(['figure', 'claim', 'verdict', 'numbers', 'flips to', 'from'])
    for v in verdicts:
        lines.append(row([v.figure, v.claim.text, f'**{v.verdict}**', v.evidence,
                          v.conditions, v.source]))
    return '\n'.join(lines)


def _cell(result: mx.MatrixResult, claim: Claim, pair: Tuple[str, mx.Design, mx.Design],
          default: mx.Variant) -> Tuple[str, bool]:
    """Symbols over the variants of ``claim``, then subject/baseline at the file's size."""
    syms = []
    for var in mx.claim_variants(claim):
        key = (pair[0], pair[1].label, var.label)
        if key not in result.rows:
            syms.append('·')
            continue
        syms.append(SYMBOL.get(result.verdict(claim, pair, var).verdict, '?'))
    v = result.verdict(claim, pair, default)
    nums = v.numbers
    num = []
    for side, design in (('subject', pair[1]), ('baseline', pair[2])):
        row = result.row(pair[0], design, default)
        num.append('div.' if row is not None and row['exit_reason'] != 'completed'
                   else deg(nums.get(side)))
    tail = f' {num[0]}/{num[1]}' if nums else ''
    return ''.join(syms) + tail, v.verdict == SUPPORTED


def matrix_table(result: mx.MatrixResult) -> str:
    """Format the interpretation matrix, with the figures each reading reproduces."""
    head = ['reading', 'self-consistent']
    for c in CLAIMS:
        vs = mx.claim_variants(c)
        if len(vs) > 1:
            sym = 'ū₂' if c.scenario.startswith('lip') else 'λ'
            head.append(f'{c.figure} ({sym} = {" ".join(v.short() for v in vs)})')
        else:
            head.append(f'{c.figure} {"yaw" if c.key == "fig5_yaw" else "tracking"}')
    head.append('reproduces')
    lines = header(head)
    pairs = [(r.key + ': ' + r.text, r.consistent, (r.plant, r.afsmc, r.lqr))
             for r in mx.READINGS]
    pairs += [(f'R1 against the {b.label}', 'yes: designed on the plant it drives',
               ('paper', mx.AFSMC, b)) for b in (mx.LQR_PLANT, mx.LQI)]
    for label, consistent, pair in pairs:
        cells: List[str] = []
        ok: Dict[str, List[bool]] = {}
        for c in CLAIMS:
            text, good = _cell(result, c, pair, mx.default_variant(c.scenario))
            cells.append(text)
            ok.setdefault(c.figure, []).append(good)
        figs = [f.split()[-1] for f, goods in ok.items() if all(goods)]
        lines.append(row([label, consistent] + cells + [', '.join(figs) or 'none']))
    return '\n'.join(lines)


def baselines_table(result: mx.MatrixResult) -> str:
    """AFSMC beside the paper's LQR and the two fair baselines, on the default variants."""
    designs = (mx.AFSMC, mx.LQR, mx.LQR_PLANT, mx.LQI)
    variants = [mx.Variant('normal'), mx.Variant('yaw_step'), mx.default_variant('loe_u2'),
                mx.Variant('lip_u2', mx.HELD), mx.default_variant('lip_u2'),
                mx.Variant('lip_u2', -0.5), mx.default_variant('loe_u1')]
    lines = header(['run'] + [d.label for d in designs])
    for var in variants:
        cells = [run_cell(result.row('paper', d, var), var.value is not None) for d in designs]
        lines.append(row([var.label] + cells))
    lim = load_scenario('lip_u2_limited')
    lines += ['', f'**Input limit (13) as one-sided thrust** ({lim.description}): the same '
              'numbers, and the largest commanded force.', '',
              *header(['design', 'settled RMS / peak dev. / peak force (N)',
                       'largest commanded force (N)', 'recovery'])]
    for d in mx.LIMITED_DESIGNS:
        lim_row = result.rows.get(('limited', d.label, 'lip_u2_limited'))
        assert lim_row is not None      # run_matrix runs every limited design
        rec = fmt_recovery(lim_row) if lim_row['exit_reason'] == 'completed' else '-'
        lines.append(row([d.label, run_cell(lim_row, True), f'{lim_row["force_peak_all"]:.2f}',
                          rec]))
    return '\n'.join(lines)


@dataclass
class Comparison:
    """What the comparison of runs says, computed (:func:`compute`); :func:`render` writes it.

    Attributes
    ----------
    title, source, label : str
        The report's title, the line that says what it covers, what the runs are.
    runs : list
        The runs, in the report's order.
    rows : list of dict
        Their metrics rows (:func:`bag_rows`).
    verdicts : list of Verdict
        Each claim's, with its flip conditions and its verdicts on the bench.
    on_bench : list of Verdict
        The recorded runs' of the hardware rig.
    matrix : MatrixResult, optional
        The interpretation matrix (not in a preview, nor without the offline parts).
    bench : RigResults, optional
        The claims on both rigs, the sweeps and the perturbation checks.
    controllers : tuple of str
        The controllers judged.
    yours : PairResults, optional
        The controllers beyond the paper's two, each in the AFSMC's place and as its
        baseline (with the offline parts only).

    """

    title: str
    source: str
    label: str
    runs: List[RunLike]
    rows: List[_Row]
    verdicts: List[Verdict]
    on_bench: List[Verdict]
    matrix: Optional[mx.MatrixResult] = None
    bench: Optional[rigs.RigResults] = None
    controllers: Tuple[str, ...] = PAPER_PAIR
    yours: Optional[anyc.PairResults] = None


#: The report's offline parts (:func:`offline_parts`): the rig jobs, and the pairs of any
#: controller beyond the paper's two (None without one).
OfflineParts = Tuple[rigs.RigResults, Optional[anyc.PairResults]]


def offline_parts(cache: Cache, progress: Optional[Callable[[str], None]] = None,
                  sweeps: bool = True, perturbations: bool = True,
                  duration: Optional[float] = None, controllers: Sequence[str] = PAPER_PAIR
                  ) -> OfflineParts:
    """Compute (or take from ``cache``) every offline part of the report; no bag needed.

    The rig jobs, with the interpretation matrix, the loop margins and the pairs of any
    controller beyond the paper's two among them: one set of jobs on the cache's processes.
    :func:`compute` calls it; ``paper_demo`` runs it beside the ROS graph to fill the cache
    the report then reads, and ``paper_offline`` beside its simulations.  The parameters
    are :func:`compare`'s.
    """
    margins: Job = ('margins', ('margins',), all_margins, (), 'loop margins')
    pairs = (anyc.pair_jobs(controllers, duration)
             if any(c not in PAPER_PAIR for c in controllers) else [])
    bench = rigs.run_rigs(cache, progress, sweeps, perturbations, None, duration,
                          [margins] + pairs)
    seed_margins(bench.alongside[0])
    yours = anyc.pair_results(controllers, duration, bench.alongside[1:]) if pairs else None
    return bench, yours


def compute(runs: Sequence[RunLike], title: str = 'hover_afsmc: comparison of runs',
            source: str = '', offline: bool = True,
            progress: Optional[Callable[[str], None]] = None, label: str = 'bags',
            cache: Optional[Cache] = None, sweeps: bool = True, perturbations: bool = True,
            duration: Optional[float] = None,
            controllers: Sequence[str] = PAPER_PAIR,
            parts: Optional[OfflineParts] = None) -> Comparison:
    """Return the comparison's data: the metrics, the verdicts and the offline parts.

    The parameters are :func:`compare`'s.
    """
    key = {s: i for i, s in enumerate(ORDER)}
    runs = sorted(runs, key=lambda r: (key.get(r.scenario, 99), r.scenario, r.controller))
    rows = bag_rows(runs, offline)
    result: Optional[mx.MatrixResult] = None
    bench: Optional[rigs.RigResults] = None
    yours = None
    if offline:
        bench, yours = parts or offline_parts(cache or Cache(None), progress, sweeps,
                                              perturbations, duration, controllers)
        result = bench.ideal if duration is None else None
    verdicts = main_verdicts(rows, result, label)
    for v in verdicts:
        v.conditions = flip_conditions(v.claim, v, result)
    if bench is not None:
        for v, (_, per) in zip(verdicts, rig_report.summary(bench)):
            v.on_bench = [(title, hv) for (title, case, _, _), hv
                          in zip(rig_report.COLUMNS, per) if case.hardware]
    on_bench = bench_verdicts(rows, label)
    for hv in on_bench:
        for v in verdicts:
            if v.claim.key == hv.claim.key:
                v.on_bench.insert(0, (f'hardware rig, {label}', hv))
    return Comparison(title, source, label, list(runs), rows, verdicts, on_bench, result,
                      bench, tuple(controllers), yours)


def render(res: Comparison, images: Sequence[Tuple[str, str]]) -> str:
    """Return report.md's Markdown; ``images``: (caption, file) of :func:`figures`."""
    title, source, label, controllers = res.title, res.source, res.label, res.controllers
    rows, verdicts, on_bench = res.rows, res.verdicts, res.on_bench
    result, bench = res.matrix, res.bench
    table = markdown_table(rows)
    lines = [f'# {title}', '']
    if source:
        lines += [source, '']
    lines += ["## 1. The paper's claims", '',
              f'A controller *tracks* when its settled RMS error (worst axis; {SETTLE_TIME:g} s '
              f'after each reference step left out) is below {math.degrees(BAND):.1f}°; the '
              'LQR *falls with obvious tracking errors* when its settled RMS is at least that '
              "and more than twice the AFSMC's.  Peaks are the largest deviation from the same "
              "controller's healthy run after the fault (a fault claim) or the largest settled "
              'error (a healthy claim).  Two settled RMS errors closer than one encoder count '
              f'({math.degrees(ENCODER_COUNT):.3f}°) are said to be so: no win for either.  '
              'Angles in degrees; "flips to" lists the conditions of the matrix below under '
              "which the verdict changes.  On the ideal rig (the paper's equations).", '',
              verdict_table(verdicts), '']
    if on_bench:
        lines += ['The recorded runs of the hardware rig, judged with one encoder count of '
                  'resolution (*not decidable on the bench*: every deciding margin is below '
                  'one count):', '', verdict_table(on_bench), '']
    if any(c not in PAPER_PAIR for c in controllers):
        lines += _your_controllers(controllers, rows, res.yours)
    if bench is not None:
        lines += rig_report.render(bench)
    if result is not None:
        cached = ' (taken from the cache)' if bench is not None and bench.cache_hits else ''
        lines += ['## 3. Interpretation matrix', '',
                  f'{result.runs} runs of 30 s on the offline simulator, which computes what '
                  'the lockstep ROS graph computes (a single run equals the graph to the last '
                  f'bit; these batched runs agree to rounding), in {result.seconds:.0f} s'
                  f'{cached}.  Each cell: the verdict at each '
                  'fault size (✓ supported, ✗ not supported, · not run), then the AFSMC and '
                  "baseline settled RMS (deg) at the scenario file's size (λ = 0.5, ū₂ = "
                  '+0.5 N).  "reproduces": the figures all of whose claims hold there.', '',
                  matrix_table(result), '',
                  '## 4. Linear analysis at rest', '',
                  "Loop gain: the plant's angular acceleration per unit of controller output "
                  "against the model the controller was designed on (Quanser's voltage model "
                  'for (44); the plant itself for the re-designed LQR and the LQI).  '
                  'Yaw/pitch coupling: yaw acceleration per pitch acceleration for a pitch '
                  'command (the poles do not show it: the two couplings of a fault scale by '
                  'C_D/K_p and its inverse, and only their product moves a pole).  AFSMC: its '
                  'PID equivalent at θ̂ = 0 (K_p N/rad, K_i N/(rad s), K_d N s/rad).  max '
                  "abs(z): the sampled loop that runs, 1 ms, the controller's own "
                  'linearization.', '', linear_markdown(linear_rows()), '',
                  'The stability proof (37)-(42) needs G of (22) symmetric, positive '
                  'semi-definite and below k0/γ² − τ/2 (docs/paper.md):', '',
                  proof_markdown(proof_rows()), '',
                  '### Phase margins on the bench', '',
                  "Each axis's loop at rest broken at its virtual input (the other axes "
                  "closed), sampled at 1 kHz, with the controller's small-signal model, the "
                  "motor lag (exactly discretized) and, in the second table, Quanser's "
                  'second-order rate filter (20 Hz, ζ = 0.6) on the angles.  Each cell: the '
                  "phase margin of roll / yaw (deg; pitch is roll's at rest); bold with the "
                  'largest abs(z) when the closed loop is unstable.  The lag alone:', '',
                  lag_margin_markdown(False), '',
                  "With Quanser's rate filter (the hardware rig's rates):", '',
                  lag_margin_markdown(True), '',
                  'Sample rate and the one-sample computation delay (QUARC): the largest '
                  'abs(z) of the closed loop and the yaw phase margin, on the ideal rig (the '
                  "controller's timing alone) and on the hardware rig's default stages:", '',
                  rate_margin_markdown(), '']
    if bench is not None:
        lines += rig_report.render_sensitivity(bench)
    if result is not None:
        lines += ['## 7. Fair baselines', '',
                  'Each cell: settled RMS error (worst axis) / peak deviation from the healthy '
                  'run (healthy: the settled peak error), its axis / largest applied rotor '
                  'force (N).  LQR re-designed: the Q, R of (44) solved on the plant it drives. '
                  " LQI: integral action, designed on the plant, with the AFSMC's small-signal "
                  'poles (matched bandwidth).', '', baselines_table(result), '']
    lines += ['## 8. Figures', '']
    for caption, name in images:
        lines += [f'### {caption}', '', f'![{caption}]({name})', '']
    lines += [f'## 9. Metrics of the {"recorded " if label == "bags" else ""}runs', '', table, '',
              'Definitions: docs/paper.md ("Metrics").', '',
              '## 10. What made this report', '', provenance_markdown(provenance()), '']
    if bench is not None:
        lines += [f'The offline parts: {bench.cache_misses} job(s) computed, {bench.cache_hits} '
                  f'taken from the cache, {bench.seconds:.0f} s.', '']
    return '\n'.join(lines)


def figures(res: Comparison, out: StrPath) -> List[Tuple[str, str]]:
    """Write the report's figures into ``out``; return (caption, file name) of each."""
    return _figures(res.runs, res.rows, res.matrix, pathlib.Path(out))


def compare(runs: Sequence[RunLike], out_dir: StrPath,
            title: str = 'hover_afsmc: comparison of runs', source: str = '',
            offline: bool = True, progress: Optional[Callable[[str], None]] = None,
            label: str = 'bags', cache: Optional[Cache] = None, sweeps: bool = True,
            perturbations: bool = True, duration: Optional[float] = None,
            controllers: Sequence[str] = PAPER_PAIR, parts: Optional[OfflineParts] = None
            ) -> Tuple[List[_Row], List[Verdict]]:
    """Write report.md, metrics.md, metrics.csv and the figures; return (rows, verdicts).

    Parameters
    ----------
    runs : list
        Objects with ``scenario``, ``controller``, ``trajectory`` and ``fault_time``
        (:class:`~hover_afsmc.analysis.bags.RecordedRun`).
    offline : bool
        Also compute the offline parts: the matrix, the flip conditions, the claims on the
        hardware rig, the sensitivity and perturbation checks, the baselines and the
        linear analysis (minutes, once: see ``cache``).
    label : str
        What the runs are, in the verdicts' "from" column (``bags``, ``offline runs``).
    cache : Cache, optional
        Where the offline parts are kept between reports (none: computed every time).
    sweeps, perturbations : bool
        Include the sensitivity sweeps of the hardware rig (eight batches) and the
        perturbation checks (one batch) in the offline parts.
    duration : float, optional
        Offline runs of this length (s) instead of the scenarios' 30 s, without the
        interpretation matrix (a preview, and the tests).
    controllers : sequence of str
        The controllers to judge: any beyond the paper's two adds the claims with each in
        the AFSMC's place and as the baseline, on both rigs, with its matrix and margins
        (:mod:`~hover_afsmc.analysis.any_controller`).
    parts : OfflineParts, optional
        The offline parts, if already computed (:func:`offline_parts` with the same
        options); else computed here.

    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = compute(runs, title, source, offline, progress, label, cache, sweeps,
                  perturbations, duration, controllers, parts)
    (out / 'metrics.md').write_text(markdown_table(res.rows) + '\n')
    write_csv(res.rows, out / 'metrics.csv')
    (out / 'report.md').write_text(render(res, figures(res, out)))
    return res.rows, res.verdicts


def _your_controllers(names: Sequence[str], rows: Sequence[_Row],
                      res: Optional[anyc.PairResults]) -> List[str]:
    """Section 1's part on the controllers named: the claims per pair, matrix, margins."""
    head = ['### The claims with the controllers you named', '']
    if res is None:
        return head + ['Left out: it needs the offline runs (without --no-offline).', '']
    pairs = anyc.pairs_of(names)
    cols = [f'{p.title} ({p.how}), {rig}' for p in pairs for rig in ('ideal', 'hardware')]
    lines = head + [
        'Each claim with the AFSMC replaced by each controller named (against the LQR of '
        '(44)), and with it as the baseline of the AFSMC; on the ideal rig and on the '
        'hardware rig (`paper` plant, `config/rigs/hardware.yaml`; one encoder count of '
        'resolution).  Each cell: the verdict, then the subject and baseline settled RMS '
        '(deg), and where the verdict on the ideal rig comes from.', '',
        *header(['figure', 'claim'] + cols)]
    for claim, per in anyc.claims_rows(res, rows):
        cells = []
        for _, ideal, hard in per:
            for v, src in ((ideal, f', {ideal.source}'), (hard, '')):
                nums = v.numbers
                tail = (f' {deg(nums.get("subject"))}/{deg(nums.get("baseline"))}'
                        if nums else '')
                cells.append(f'**{v.verdict}**{tail}{src}')
        lines.append(row([claim.figure, claim.text] + cells))
    lines.append('')
    if res.full:
        mhead = ['pair'] + [f'{c.figure} ({" ".join(v.short() for v in mx.claim_variants(c))})'
                            if len(mx.claim_variants(c)) > 1 else c.figure for c in CLAIMS]
        lines += ['The same pairs over every fault size of the interpretation matrix (ideal '
                  'rig, `paper` plant): the verdict at each size, then the settled RMS at '
                  "the scenario file's size, as in section 3.", '',
                  *header(mhead)]
        for p in pairs:
            cells = [_cell(res.ideal, c, (anyc.PLANT,) + p.designs,
                           mx.default_variant(c.scenario))[0] for c in CLAIMS]
            lines.append(row([f'{p.title} ({p.how})'] + cells))
        lines.append('')
    lines += ["Phase margins of each controller's linear loop at rest, from its small-signal "
              'model (section 4 has the method):', '', anyc.margins_markdown(names), '']
    return lines


def _figures(runs: Sequence[RunLike], rows: Sequence[_Row], result: Optional[mx.MatrixResult],
             out: pathlib.Path) -> List[Tuple[str, str]]:
    images: List[Tuple[str, str]] = []
    groups: Dict[str, Dict[str, Union[RunLike, OfflineRun]]] = {}
    for run in runs:
        groups.setdefault(run.scenario, {})[run.controller] = run
    if result is not None and 'yaw_step' not in groups:
        for d in (mx.AFSMC, mx.LQR):
            tr = result.trajectories.get(('paper', d.label, 'yaw_step'))
            if tr is not None:
                groups.setdefault('yaw_step (offline)', {})[d.controller] = OfflineRun(tr)
    for scen, group in groups.items():
        fault = next((r.fault_time for r in group.values()), None)
        fig = FIGURE_OF.get(scen.split(' ')[0])
        name = f'attitude_{scen.split(" ")[0]}.png'
        attitude_figure({c: r.trajectory for c, r in group.items()}, out / name,
                        scen + (f' (paper Fig. {fig})' if fig else ''), fault)
        images.append((f'{scen}: roll, pitch and yaw', name))
    for scen, group in groups.items():
        for c, r in sorted(group.items()):
            fname = f'forces_{scen.split(" ")[0]}_{c}.png'
            forces_figure(r.trajectory, out / fname, f'{scen} / {c}: rotor forces',
                          r.fault_time)
            images.append((f'{scen} / {c}: rotor forces commanded and applied', fname))
    peaks: Dict[str, Dict[str, Tuple[float, float]]] = {}
    for m in rows:
        peaks.setdefault(m['scenario'], {})[m['controller']] = (m['force_peak_all'],
                                                                m['applied_peak_all'])
    if result is not None:
        for var in (mx.Variant('normal'), mx.Variant('yaw_step'), mx.default_variant('loe_u2'),
                    mx.default_variant('lip_u2'), mx.default_variant('loe_u1')):
            for d in (mx.LQR_PLANT, mx.LQI):
                mrow = result.row('paper', d, var)
                if mrow is not None:
                    peaks.setdefault(var.scenario, {})[d.label] = (mrow['force_peak_all'],
                                                                   mrow['applied_peak_all'])
    peak_forces_figure(peaks, out / 'peak_forces.png', 'largest rotor force per run')
    images.append(('largest commanded and applied rotor force per run', 'peak_forces.png'))
    return images


class OfflineRun:
    """An offline trajectory in the shape of a recorded run (:class:`RunLike`)."""

    def __init__(self, trajectory: Trajectory, scenario: Optional[str] = None,
                 fault_time: Optional[float] = None) -> None:
        self.trajectory = trajectory
        self.scenario = scenario if scenario is not None else trajectory.scenario
        self.fault_time = fault_time
        self.controller = trajectory.controller

    @property
    def label(self) -> str:
        """Return ``scenario/controller``."""
        return f'{self.scenario}/{self.controller}'
