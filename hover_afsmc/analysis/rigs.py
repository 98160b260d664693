"""The paper's claims on both rigs, and what decides them silently.

A *rig case* is one configuration of the bench (:class:`RigCase`): the hardware rig with
the controller settings of ``config/rigs/hardware.yaml`` (:func:`settings_path`), or that
with one stage changed (the motor lag, the rate filter's cutoff).  Each case is one batch
of :func:`~hover_afsmc.core.simulator.simulate_many` (a batch shares the rig's stages):
the claims' scenarios at the scenario files' fault sizes, on the ``paper`` and ``quanser``
plant sets, with the designs asked for.  The ideal rig's runs are the interpretation
matrix's (:func:`~hover_afsmc.analysis.matrix.run_matrix`).

Beside the rigs, :func:`run_perturbations` runs the ideal rig's claims again with small
perturbations that break the exact cancellations some results rest on (on the bench: its
asymmetries, :data:`BENCH_PERTURBATIONS`), and the settle
window and band of the metrics are varied on the runs already made
(:data:`WINDOWS`).  Every job goes through a :class:`~hover_afsmc.analysis.cache.Cache`.
"""

from dataclasses import dataclass, field, fields, replace
import functools
import math
import pathlib
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis.cache import Cache, Job
from hover_afsmc.analysis.claims import Claim, CLAIMS, ENCODER_COUNT, judge, Verdict
from hover_afsmc.analysis.tables import setting
from hover_afsmc.core.config import config_dir
from hover_afsmc.core.metrics import BAND, SETTLE_TIME
from hover_afsmc.core.controllers import design_class
from hover_afsmc.core.runconfig import parse_override, read_params_file, resolve
from hover_afsmc.core.scenario import Scenario

#: The plant sets each rig case runs on: the scenarios' own, and the bench's constants.
PLANTS: Tuple[str, ...] = ('paper', 'quanser')
#: The scenarios of the claims, at the scenario files' fault sizes.
CLAIM_SCENARIOS: Tuple[str, ...] = ('normal', 'yaw_step', 'loe_u2', 'lip_u2', 'loe_u1')
#: (settle window (s), band (rad)) pairs of the sensitivity of the metrics themselves.
WINDOWS: Tuple[Tuple[float, float], ...] = tuple(
    (s, math.radians(b)) for s in (0.5, 1.0, 2.0) for b in (0.05, 0.1, 0.2))

#: The LQR of (44) in the force reading, stated (the hardware settings read it in volts).
LQR_FORCE = mx.Design('LQR (44)', 'lqr', (('output', 'force'),))
#: The designs run on every rig case: the subject and the two baselines of the bench.
SWEEP_DESIGNS: Tuple[mx.Design, ...] = (mx.AFSMC, mx.LQR_VOLTS, mx.LQI)
#: The designs of the hardware comparison (the readings' LQRs, the fair baselines).
HARDWARE_DESIGNS: Tuple[mx.Design, ...] = (mx.AFSMC, LQR_FORCE, mx.LQR_VOLTS, mx.LQR_PLANT,
                                           mx.LQI)
#: The LQR of the bench: (44) at its design gain, in volts.
BENCH_LQR = mx.LQR_VOLTS


def settings_path() -> pathlib.Path:
    """Return the parameter file of the hardware rig as the report runs it."""
    return config_dir() / 'rigs' / 'hardware.yaml'


def settings() -> Dict[str, Dict[str, Any]]:
    """Return the settings file's values: node -> {parameter: value}."""
    return read_params_file(settings_path())


def _value(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


@dataclass(frozen=True)
class Ablation:
    """One controller setting of the hardware rig, undone: what happens without it."""

    design: mx.Design
    controller: str
    name: str
    setting: Any
    without: Any


def ablations() -> List[Ablation]:
    """Return one design per setting of the settings file, with that setting undone.

    Undone means the package's default; a setting equal to its default (a boolean the file
    states, such as ``anti_windup``) is negated.  The LQR's ``output`` undone is the LQR of
    (44) in the force reading, :data:`LQR_FORCE`.
    """
    out: List[Ablation] = []
    vals = settings()
    for c in ('afsmc', 'lqi', 'lqr'):
        default = design_class(c)()
        for name, value in vals.get(f'{c}_controller', {}).items():
            if name not in {f.name for f in fields(default)}:
                continue
            value, base = _value(value), getattr(default, name)
            if value == base:
                if not isinstance(value, bool):
                    continue
                base = not value
            if c == 'lqr' and name == 'output':
                out.append(Ablation(LQR_FORCE, c, name, value, base))
                continue
            label = f'{c.upper()} without {name} ({setting(base)})'
            out.append(Ablation(mx.Design(label, c, ((name, base),)), c, name, value, base))
    return out


@dataclass(frozen=True)
class RigCase:
    """One configuration of the bench: the hardware settings file and ``-p`` overrides.

    ``key`` names it in tables (``hardware``, ``τ = 20 ms``).  The ideal rig is
    :data:`IDEAL` (no file, no override).
    """

    key: str
    overrides: Tuple[str, ...] = ()
    hardware: bool = True
    #: Shorter runs than the scenarios' (s), for tests; None = the scenarios' own.
    duration: Optional[float] = None

    def scenario(self, name: str) -> Scenario:
        """Return scenario ``name`` resolved for this case (the package's defaults below)."""
        return _case_scenario(self, name)

    @property
    def resolution(self) -> float:
        """Return what the case's angles are known to (rad): one encoder count, or 0."""
        if not self.hardware:
            return 0.0
        return self.scenario('normal').rig.angle_step

    def label(self, plant: str) -> str:
        """Return the row label of this case on ``plant``: ``hardware:paper``; ideal: ``paper``.

        The ideal rig's rows are labelled as the interpretation matrix labels them.
        """
        return f'{self.key}:{plant}' if self.hardware else plant


@functools.lru_cache(maxsize=None)
def _case_scenario(case: RigCase, name: str) -> Scenario:
    """Resolve scenario ``name`` for a case, once per (case, name) in a process."""
    files = [settings_path()] if case.hardware else []
    sc = resolve(name, files, [parse_override(o) for o in case.overrides]).scenario
    if case.duration is not None:
        sc = replace(sc, sim=replace(sc.sim, duration=case.duration))
    return sc


IDEAL = RigCase('ideal', hardware=False)
HARDWARE = RigCase('hardware')
#: The motor lag swept (s), beside the default 4.8 ms of :data:`HARDWARE`.
TAUS: Tuple[float, ...] = (0.0, 0.01, 0.02, 0.03, 0.05)
#: The rate filter's cutoff swept (Hz), beside Quanser's 20 Hz of :data:`HARDWARE`.
CUTOFFS: Tuple[float, ...] = (5.0, 10.0, 40.0)
TAU_CASES = tuple(RigCase(f'τ = {t * 1e3:g} ms', (f'plant_sim:motor_tau:={t!r}',))
                  for t in TAUS)
CUTOFF_CASES = tuple(RigCase(f'rate filter {f:g} Hz', (f'plant_sim:rate_cutoff:={f!r}',))
                     for f in CUTOFFS)

#: The operating point swept: the bias, the rate limit, and (14) with its current limit
#: in place of the lag (none, the 5 A peak rating, the 3 A continuous one; the propeller's
#: inertia not published: the motor's alone, and three times it added).
OPERATING_CASES = (
    RigCase('bias 0 V', ('plant_sim:bias_voltage:=0.0',)),
    RigCase('bias 1 V', ('plant_sim:bias_voltage:=1.0',)),
    RigCase('bias 3 V', ('plant_sim:bias_voltage:=3.0',)),
    RigCase('no rate limit', ('plant_sim:command_rate_limit:=0.0',)),
    RigCase('(14), no current limit', ('plant_sim:motor_model:=electrical',
                                       'plant_sim:current_limit:=0.0')),
    RigCase('(14), 5 A', ('plant_sim:motor_model:=electrical',)),
    RigCase('(14), 3 A', ('plant_sim:motor_model:=electrical', 'plant_sim:current_limit:=3.0')),
    RigCase('(14), 5 A, J_p = 3 J_m', ('plant_sim:motor_model:=electrical',
                                       'plant_sim:prop_inertia:=5.73e-06')),
)


def claim_variant(name: str) -> mx.Variant:
    """Return the variant of a claim's scenario at the scenario file's fault size."""
    return mx.default_variant(name)


def run_case(case: RigCase, designs: Sequence[mx.Design], plants: Sequence[str] = PLANTS,
             windows: Sequence[Tuple[float, float]] = (),
             window_designs: Sequence[mx.Design] = ()) -> mx.MatrixResult:
    """Simulate ``designs`` on the claims' scenarios under ``case``, one batch.

    Rows are keyed (``case.label(plant)``, design label, variant label), as the matrix's.
    """
    t0 = time.perf_counter()
    pairs = []
    keys = set()
    for plant in plants:
        for name in CLAIM_SCENARIOS:
            var = claim_variant(name)
            sc = mx.vary(case.scenario(name), var, plant)
            for d in designs:
                pairs.append((case.label(plant), d, sc))
            for d in window_designs:
                keys.add((case.label(plant), d.label, var.label))
    result = mx.run_designs(pairs, windows=windows, window_keys=keys)
    result.seconds = time.perf_counter() - t0
    return result


#: The perturbations of :func:`run_perturbations`: key -> what it changes.
PERTURBATIONS: Dict[str, str] = {
    'J': 'J_φ = J_θ + 1e-3 kg·m² (plant and model)',
    'psi0': 'ψ₀ = 1e-6 rad at the start',
    'pinv': 'L⁻ of (19) by numpy.linalg.pinv instead of Lᵀ(LLᵀ)⁻¹',
}
#: The bench's perturbation checks: its asymmetries, each a stage of the rig (core/rig.py),
#: none published: K_f per rotor, J_phi != J_theta (plant and model), the yaw bearing's
#: friction, the encoders' zeros.
BENCH_PERTURBATIONS: Dict[str, Tuple[str, ...]] = {
    'K_f ±5 %': ('plant_sim:thrust_scale:=[1.05, 0.95, 0.95, 1.05]',),
    'J_φ = J_θ + 1e-3': ('plant_sim:J_phi:=0.0562',),
    'yaw friction': ('plant_sim:yaw_viscous:=0.002', 'plant_sim:yaw_coulomb:=0.001'),
    'encoder zeros': ('plant_sim:encoder_offset:=[0.3, -0.2, 0.45]',),
}
BENCH_PERTURBATION_CASES = tuple(RigCase(k, v) for k, v in BENCH_PERTURBATIONS.items())
#: The designs of the perturbation checks, on the claims' scenarios.
PERTURBED_DESIGNS: Tuple[mx.Design, ...] = (mx.AFSMC, mx.LQR, mx.LQI)


def run_perturbations(duration: Optional[float] = None) -> mx.MatrixResult:
    """Run the ideal rig's claims again under each of :data:`PERTURBATIONS`, one batch.

    Rows are keyed (perturbation key, design label, variant label).  Beside the claims'
    designs: reading R7's AFSMC (literal surface, update after the output) on the healthy
    runs, and the designs of ``lip_u2_limited`` (the benefit of anti-windup).  ``duration``
    (s) shortens the runs (tests).
    """
    t0 = time.perf_counter()
    pairs: List[Tuple[str, mx.Design, Scenario]] = []
    ideal = replace(IDEAL, duration=duration)
    limited = ideal.scenario('lip_u2_limited')
    for key in PERTURBATIONS:
        for name in CLAIM_SCENARIOS:
            sc = _perturbed(key, mx.vary(ideal.scenario(name), claim_variant(name)))
            pairs += [(key, d, sc) for d in PERTURBED_DESIGNS]
            if name in ('normal', 'yaw_step'):
                pairs.append((key, mx.AFSMC_LITERAL_AFTER, sc))
        pairs += [(key, d, _perturbed(key, limited)) for d in mx.LIMITED_DESIGNS]
    x0 = [0.0] * 6
    x0[4] = 1e-6
    result = mx.run_designs(pairs, x0={'psi0': x0}, inverse={'pinv': 'pinv'})
    result.seconds = time.perf_counter() - t0
    return result


def _perturbed(key: str, sc: Scenario) -> Scenario:
    if key == 'J':
        return replace(sc, plant=replace(sc.plant, J_phi=sc.plant.J_theta + 1e-3))
    return sc


@dataclass
class RigResults:
    """Everything the report's sections on the rigs need, and what it cost."""

    ideal: mx.MatrixResult
    hardware: mx.MatrixResult
    sweeps: Dict[str, mx.MatrixResult] = field(default_factory=dict)
    perturbed: Optional[mx.MatrixResult] = None
    #: The results of the caller's jobs run alongside (:func:`run_rigs`' ``alongside``).
    alongside: List[Any] = field(default_factory=list)
    seconds: float = 0.0
    cache_hits: int = 0
    cache_misses: int = 0

    def row(self, case: RigCase, plant: str, design: mx.Design, variant: mx.Variant
            ) -> Optional[Dict[str, Any]]:
        """Return the metrics row of one run of a case (the ideal case: the matrix's)."""
        if not case.hardware:
            return self.ideal.row(plant, design, variant)
        res = self.hardware if case.key == HARDWARE.key else self.sweeps.get(case.key)
        return None if res is None else res.row(case.label(plant), design, variant)

    def verdict(self, claim: Claim, case: RigCase, plant: str, subject: mx.Design,
                baseline: mx.Design, band: float = BAND) -> Verdict:
        """Judge ``claim`` under ``case`` on ``plant`` (one count of resolution on the bench)."""
        var = claim_variant(claim.scenario)
        return judge(claim, self.row(case, plant, subject, var),
                     self.row(case, plant, baseline, var), (subject.label, baseline.label),
                     band, case.resolution)


def matrix_job() -> Job:
    """Return the job of the interpretation matrix with the window rows of the claims' designs."""
    keep = {(d.label, 'yaw_step') for d in (mx.AFSMC, mx.LQR)}
    keys = {('paper', d.label, claim_variant(n).label)
            for d in (mx.AFSMC, mx.LQR, mx.LQI) for n in CLAIM_SCENARIOS}
    return ('matrix', ('matrix', sorted(keep), WINDOWS, sorted(keys)), mx.run_matrix,
            (None, keep, WINDOWS, keys), 'matrix: the readings and the baselines, one batch '
            'per plant')


def ideal_matrix(cache: Cache, progress: Optional[Callable[[str], None]] = None
                 ) -> mx.MatrixResult:
    """Return the interpretation matrix (:func:`matrix_job`, cached)."""
    result: mx.MatrixResult = cache.get_all([matrix_job()], progress)[0]
    return result


#: The ideal rig's designs when the interpretation matrix is not at hand (short runs).
IDEAL_DESIGNS: Tuple[mx.Design, ...] = (mx.AFSMC, mx.LQR, mx.LQR_VOLTS, mx.LQR_PLANT, mx.LQI,
                                        mx.AFSMC_LITERAL_AFTER)


def quick_ideal(duration: float) -> mx.MatrixResult:
    """Return the ideal rig's rows of the claims in runs of ``duration`` s (tests, previews).

    The designs of :data:`IDEAL_DESIGNS` on the claims' scenarios and both plants, and the
    designs of ``lip_u2_limited`` under the label ``limited``, as the matrix has them.
    """
    case = replace(IDEAL, duration=duration)
    res = run_case(case, IDEAL_DESIGNS, PLANTS, WINDOWS, (mx.AFSMC, mx.LQR, mx.LQI))
    lim = case.scenario('lip_u2_limited')
    return mx.run_designs([('limited', d, lim) for d in mx.LIMITED_DESIGNS], result=res)


def run_rigs(cache: Cache, progress: Optional[Callable[[str], None]] = None,
             sweeps: bool = True, perturbations: bool = True,
             ideal: Optional[mx.MatrixResult] = None,
             duration: Optional[float] = None, alongside: Sequence[Job] = ()) -> RigResults:
    """Run (or take from ``cache``) every job of the report's sections on the rigs.

    Parameters
    ----------
    cache : Cache
    progress : callable, optional
        Told what is being computed.
    sweeps, perturbations : bool
        Include the sensitivity sweeps (motor lag, rate filter cutoff, the operating
        point; fifteen batches) and
        the perturbation checks (one batch on the ideal rig, one per
        :data:`BENCH_PERTURBATIONS` on the bench).
    ideal : MatrixResult, optional
        The interpretation matrix, if already at hand; else computed as one of the jobs
        (:func:`matrix_job`).
    duration : float, optional
        Runs of this length (s) instead of the scenarios' (tests, previews; the claims'
        tests are defined on the scenarios' 30 s).  Without ``ideal``, the ideal rig's
        runs are then :func:`quick_ideal`'s.
    alongside : sequence of Job
        The caller's own jobs (the report's loop margins, the batches of your controllers),
        run on the same processes after the two longest batches; their results are
        :attr:`RigResults.alongside`.

    """
    t0 = time.perf_counter()
    hits, misses = cache.hits, cache.misses
    say = progress or (lambda m: None)
    if ideal is None and duration is not None:
        ideal = cache.get('quick-ideal', (duration, IDEAL_DESIGNS, WINDOWS),
                          lambda: quick_ideal(duration))
    hw_designs = HARDWARE_DESIGNS + tuple(a.design for a in ablations()
                                          if a.design not in HARDWARE_DESIGNS)

    def job(case: RigCase, designs: Sequence[mx.Design], windows: bool) -> Job:
        return ('rig', (case, tuple(designs), PLANTS, WINDOWS if windows else ()), run_case,
                (case, designs, PLANTS, WINDOWS if windows else (),
                 SWEEP_DESIGNS if windows else ()),
                f'rig {case.key}: {len(designs)} designs x {len(CLAIM_SCENARIOS)} scenarios x '
                f'{len(PLANTS)} plants, one batch')

    sweep_cases = TAU_CASES + CUTOFF_CASES + OPERATING_CASES if sweeps else ()
    bench_cases = BENCH_PERTURBATION_CASES if perturbations else ()
    # The matrix (without ``ideal``) first: the longest job starts at once.
    jobs = [matrix_job()] if ideal is None else []
    jobs.append(job(replace(HARDWARE, duration=duration), hw_designs, True))
    jobs += alongside
    jobs += [job(replace(c, duration=duration), SWEEP_DESIGNS, False) for c in sweep_cases]
    if perturbations:
        jobs.append(('perturbed', (tuple(PERTURBATIONS), PERTURBED_DESIGNS, duration),
                     run_perturbations, (duration,),
                     'perturbation checks: one batch on the ideal rig'))
    jobs += [job(replace(c, duration=duration), SWEEP_DESIGNS, False) for c in bench_cases]
    # Independent batches: on as many processes as the cache is given.
    done = cache.get_all(jobs, say)
    if ideal is None:
        ideal = done.pop(0)
    out = RigResults(ideal, done.pop(0))
    out.alongside = [done.pop(0) for _ in alongside]
    for case in sweep_cases:
        out.sweeps[case.key] = done.pop(0)
    if perturbations:
        out.perturbed = done.pop(0)
    for case in bench_cases:
        out.sweeps[case.key] = done.pop(0)
    out.seconds = time.perf_counter() - t0
    out.cache_hits, out.cache_misses = cache.hits - hits, cache.misses - misses
    return out


__all__ = ['Ablation', 'BENCH_LQR', 'BENCH_PERTURBATIONS', 'BENCH_PERTURBATION_CASES',
           'CLAIMS', 'CLAIM_SCENARIOS', 'CUTOFF_CASES',
           'ENCODER_COUNT', 'HARDWARE', 'IDEAL', 'LQR_FORCE', 'OPERATING_CASES',
           'PERTURBATIONS', 'PLANTS',
           'RigCase', 'RigResults', 'SETTLE_TIME', 'TAU_CASES', 'WINDOWS', 'ablations',
           'ideal_matrix', 'run_case', 'run_perturbations', 'run_rigs', 'settings',
           'settings_path']
