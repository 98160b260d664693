"""The interpretation matrix: readings of the paper by fault sizes, on the offline simulator.

The paper leaves open choices that change its results (docs/paper.md): the units of the
LQR output, the plant constants, the surface form and the update order of the AFSMC, the
fault sizes lambda and u_bar.  A :class:`Reading` fixes the first four; a
:class:`Variant` fixes a scenario and its fault size.  :func:`run_matrix` simulates every
design needed on every variant, as a few batches of :func:`simulate_many`, and judges each
claim under each reading and variant with :func:`~hover_afsmc.analysis.claims.judge`.
"""

from dataclasses import dataclass, field, replace
import functools
import math
import time
from typing import Any, Callable, Collection, Dict, List, Mapping, Optional, Sequence, Tuple
from typing import Union

import numpy.typing as npt

from hover_afsmc.analysis.claims import Claim, CLAIMS, judge, Verdict
from hover_afsmc.core.faults import FaultMode
from hover_afsmc.core.metrics import run_metrics
from hover_afsmc.core.params import PLANT_PRESETS, PlantParams
from hover_afsmc.core.reference import SquareWave
from hover_afsmc.core.scenario import Scenario
from hover_afsmc.core.runconfig import load_scenario
from hover_afsmc.core.simulator import simulate_many, Trajectory

#: The ``value`` of a lock-in-place variant that holds the force applied at the fault.
HELD = math.inf


@dataclass(frozen=True)
class Design:
    """A registered controller with design overrides; ``label`` names it in tables."""

    label: str
    controller: str
    overrides: Tuple[Tuple[str, object], ...] = ()

    def params(self, scenario: Scenario) -> Any:
        """Return the design dataclass: the scenario's, with the overrides applied."""
        return replace(scenario.controller_params(self.controller), **dict(self.overrides))


AFSMC = Design('AFSMC', 'afsmc')
AFSMC_LITERAL = Design('AFSMC s=e+k de', 'afsmc', (('surface', 'e_plus_k_de'),))
AFSMC_AFTER = Design('AFSMC after', 'afsmc', (('update', 'after_output'),))
AFSMC_LITERAL_AFTER = Design('AFSMC s=e+k de, after', 'afsmc',
                             (('surface', 'e_plus_k_de'), ('update', 'after_output')))
AFSMC_NO_AW = Design('AFSMC no anti-windup', 'afsmc', (('anti_windup', False),))
LQR = Design('LQR (44)', 'lqr')
LQR_VOLTS = Design('LQR (44) volts', 'lqr', (('output', 'volts'),))
LQR_PLANT = Design('LQR re-designed', 'lqr', (('gain', 'plant'),))
LQI = Design('LQI', 'lqi')
LQI_NO_AW = Design('LQI no anti-windup', 'lqi', (('anti_windup', False),))

#: The comparison designs: the paper's LQR and the two fair baselines.
BASELINES = (LQR, LQR_PLANT, LQI)

#: The designs run on ``lip_u2_limited`` (one-sided input limit): anti-windup on and off.
LIMITED_DESIGNS = (AFSMC, AFSMC_NO_AW, LQR, LQI, LQI_NO_AW)


@dataclass(frozen=True)
class Reading:
    """One reading of the paper: plant constants and the two controllers as read."""

    key: str
    text: str
    plant: str
    afsmc: Design
    lqr: Design
    consistent: str


READINGS = (
    Reading('R1', 'default: LQR output in N, `paper` plant, s = de + k e, update before output',
            'paper', AFSMC, LQR,
            'no: (44) is designed in volts; on forces the loop gain is 8.4x (roll, pitch) '
            'and 278x (yaw) its design'),
    Reading('R2', 'LQR output in volts (K_f, K_t), `paper` plant', 'paper', AFSMC, LQR_VOLTS,
            "no: needs the yaw ratio K_t/K_f = 0.030 m of the LQR's own model; the plant's "
            'C_D/K_p is 1 m'),
    Reading('R3', 'LQR output in N, `quanser` plant', 'quanser', AFSMC, LQR,
            'no: as R1, the gain is 8.4x and 278x its design'),
    Reading('R4', 'LQR output in volts, `quanser` plant', 'quanser', AFSMC, LQR_VOLTS,
            'yes: the LQR runs at its design gain, forces = K_f V, yaw ratio K_t/K_f'),
    Reading('R5', 'AFSMC s = e + k de as printed in (23)', 'paper', AFSMC_LITERAL, LQR,
            'as R1; the surface has a 10 s time constant'),
    Reading('R6', 'AFSMC update after the output (31)-(32) as printed', 'paper', AFSMC_AFTER,
            LQR, 'as R1'),
    Reading('R7', 'both: s = e + k de and update after the output', 'paper',
            AFSMC_LITERAL_AFTER, LQR, 'as R1; the sampled yaw loop is unstable (|z| = 1.08)'),
)


@dataclass(frozen=True)
class Variant:
    """A scenario and its fault size.

    ``value``: lambda (loss of effectiveness), u_bar in N or :data:`HELD` (lock-in-place),
    None (a healthy scenario).
    """

    scenario: str
    value: Optional[float] = None

    @property
    def label(self) -> str:
        """Return e.g. ``loe_u2 lambda=0.25``, ``lip_u2 u=held``, ``normal``."""
        if self.value is None:
            return self.scenario
        if self.scenario.startswith('lip'):
            return f'{self.scenario} u={"held" if self.value == HELD else f"{self.value:g}"}'
        return f'{self.scenario} lambda={self.value:g}'

    def short(self) -> str:
        """Return the value alone: ``0.25``, ``held``, ``+0.5``."""
        if self.value is None:
            return ''
        if self.value == HELD:
            return 'held'
        if self.scenario.startswith('lip') and self.value != 0.0:
            return f'{self.value:+g}'
        return f'{self.value:g}'


LAMBDAS = (0.1, 0.25, 0.5, 0.75)
STUCK = (HELD, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
VARIANTS = ((Variant('normal'), Variant('yaw_step'))
            + tuple(Variant('loe_u2', v) for v in LAMBDAS)
            + tuple(Variant('lip_u2', v) for v in STUCK)
            + tuple(Variant('loe_u1', v) for v in LAMBDAS))


@functools.lru_cache(maxsize=None)
def default_variant(scenario_name: str) -> Variant:
    """Return the :class:`Variant` of a shipped scenario file with its own fault size."""
    sc = load_scenario(scenario_name)
    if not sc.faults:
        return Variant(scenario_name)
    (f,) = sc.faults
    if f.mode is FaultMode.LOCK_IN_PLACE:
        return Variant(scenario_name, HELD if f.stuck_at is None else f.stuck_at)
    return Variant(scenario_name, f.effectiveness)


def with_preset(plant_params: PlantParams, current: str, preset: str) -> PlantParams:
    """Move ``plant_params`` from preset ``current`` to preset ``preset``.

    The constants in which the two presets differ are taken from ``preset``; overrides
    such as the input limit stay.
    """
    a, b = PLANT_PRESETS[current], PLANT_PRESETS[preset]
    return replace(plant_params, **{f: getattr(b, f) for f in vars(a)
                                    if getattr(a, f) != getattr(b, f)})


def variant_scenario(variant: Variant, plant: str = 'paper',
                     _cache: Dict[str, Scenario] = {}) -> Scenario:
    """Return the Scenario of ``variant`` on the plant preset ``plant``."""
    if variant.scenario not in _cache:
        _cache[variant.scenario] = load_scenario(variant.scenario)
    return vary(_cache[variant.scenario], variant, plant)


def vary(sc: Scenario, variant: Variant, plant: str = 'paper') -> Scenario:
    """Return ``sc`` (the scenario of ``variant``, resolved) at its fault size, on ``plant``."""
    if sc.plant_set != plant:
        sc = replace(sc, plant_set=plant, plant=with_preset(sc.plant, sc.plant_set, plant))
    if variant.value is not None:
        (f,) = sc.faults
        if f.mode is FaultMode.LOCK_IN_PLACE:
            f = replace(f, stuck_at=None if variant.value == HELD else variant.value)
        else:
            f = replace(f, effectiveness=variant.value)
        sc = replace(sc, faults=(f,))
    return replace(sc, name=variant.label)


@dataclass
class MatrixResult:
    """Metrics rows by (plant, design label, variant label), and what it took.

    ``window_rows`` holds the rows of some runs recomputed with other settle windows and
    bands: (plant, design label, variant label, settle (s), band (rad)) -> row.
    """

    rows: Dict[Tuple[str, str, str], Dict[str, Any]]
    trajectories: Dict[Tuple[str, str, str], Trajectory]
    runs: int = 0
    seconds: float = 0.0
    window_rows: Dict[Tuple[str, str, str, float, float], Dict[str, Any]] = field(
        default_factory=dict)

    def row(self, plant: str, design: Design, variant: Variant) -> Optional[Dict[str, Any]]:
        """Return the metrics row of one run, or None."""
        return self.rows.get((plant, design.label, variant.label))

    def verdict(self, claim: Claim, reading_or_pair: Union[Reading, Tuple[str, Design, Design]],
                variant: Variant) -> Verdict:
        """Judge ``claim`` on ``variant`` under a Reading, or a (plant, subject, baseline)."""
        if isinstance(reading_or_pair, Reading):
            plant, subj, base = (reading_or_pair.plant, reading_or_pair.afsmc,
                                 reading_or_pair.lqr)
        else:
            plant, subj, base = reading_or_pair
        return judge(claim, self.row(plant, subj, variant), self.row(plant, base, variant),
                     (subj.label, base.label))


def run_designs(pairs: Sequence[Tuple[Any, ...]], plant: str = 'paper',
                keep: Collection[Tuple[str, str]] = (), result: Optional[MatrixResult] = None,
                x0: Optional[Mapping[str, npt.ArrayLike]] = None,
                inverse: Optional[Mapping[str, str]] = None,
                windows: Sequence[Tuple[float, float]] = (),
                window_keys: Collection[Tuple[str, str, str]] = ()) -> MatrixResult:
    """Simulate (design, scenario) pairs as one batch and add their metrics rows.

    A pair may carry its own plant label, (label, design, scenario); else ``plant`` is
    the label.  Rows are keyed (plant label, design label, scenario name).  A faulty
    scenario is compared with the same design on its healthy twin (the ``normal``
    variant, or the scenario without faults), added to the batch when it is not among
    ``pairs``.  ``keep``: (design label, scenario name) pairs whose trajectories are kept.
    ``x0`` and ``inverse``: a label's initial state and allocation inverse
    (:func:`~hover_afsmc.core.simulator.simulate_many`), its healthy twins' too.
    ``windows``: (settle, band) pairs with which the runs of ``window_keys`` (label, design
    label, scenario name) are measured again, into :attr:`MatrixResult.window_rows`.
    """
    result = result or MatrixResult({}, {})
    x0, inverse = x0 or {}, inverse or {}
    runs = [p if len(p) == 3 else (plant,) + tuple(p) for p in pairs]
    have = {(lab, d.label, sc.name) for lab, d, sc in runs}
    for lab, d, sc in list(runs):
        twin = _healthy_twin(sc)
        if twin is not None and (lab, d.label, twin.name) not in have:
            runs.append((lab, d, twin))
            have.add((lab, d.label, twin.name))
    trajs = simulate_many([(sc, d.controller, d.params(sc)) for _, d, sc in runs],
                          x0=[x0.get(lab) for lab, _, _ in runs],
                          inverse=[inverse.get(lab, 'right_inverse') for lab, _, _ in runs])
    by = {(lab, d.label, sc.name): tr for (lab, d, sc), tr in zip(runs, trajs)}
    for (lab, d, sc), tr in zip(runs, trajs):
        twin = _healthy_twin(sc)
        healthy = by[(lab, d.label, twin.name)] if twin is not None else None
        edges = SquareWave(sc.reference).edges(sc.sim.duration)
        row = run_metrics(tr, healthy, sc.fault_time, edges)
        row['design'] = d.label
        result.rows[(lab, d.label, sc.name)] = row
        if (d.label, sc.name) in keep:
            result.trajectories[(lab, d.label, sc.name)] = tr
        if (lab, d.label, sc.name) in window_keys:
            for settle, band in windows:
                w = run_metrics(tr, healthy, sc.fault_time, edges, settle, band)
                w['design'] = d.label
                result.window_rows[(lab, d.label, sc.name, settle, band)] = w
    result.runs += len(runs)
    return result


def _healthy_twin(sc: Scenario) -> Optional[Scenario]:
    """Return the healthy run a faulty variant is compared with."""
    if not sc.faults:
        return None
    base = sc.name.split(' ')[0]
    if base in ('loe_u2', 'lip_u2', 'loe_u1'):
        # The same plant, reference, rig and designs without the fault: ``normal``.
        return replace(sc, name='normal', faults=())
    return replace(sc.healthy(), name=f'{base}_healthy')


def run_matrix(progress: Optional[Callable[[str], None]] = None,
               keep: Collection[Tuple[str, str]] = (),
               windows: Sequence[Tuple[float, float]] = (),
               window_keys: Collection[Tuple[str, str, str]] = ()) -> MatrixResult:
    """Run the matrix: every reading's designs and the baselines, one batch per plant.

    The designs of the default reading, the baselines and the LQR readings run on every
    variant; the other AFSMC readings on the scenario files' own fault sizes; the designs
    of :data:`LIMITED_DESIGNS` on ``lip_u2_limited``.  All of it, about 170 runs of 30 s
    on three plants, is one batch of :func:`simulate_many`.  ``windows`` and
    ``window_keys``: as :func:`run_designs`.
    """
    t0 = time.perf_counter()
    result = MatrixResult({}, {})
    own = [default_variant(name) for name in ('normal', 'yaw_step', 'loe_u2', 'lip_u2',
                                              'loe_u1')]
    plan: Dict[str, Dict[Design, Sequence[Variant]]] = {}
    for r in READINGS:
        for d in (r.afsmc, r.lqr):
            full = d in (AFSMC,) or d.controller != 'afsmc'
            plan.setdefault(r.plant, {}).setdefault(d, VARIANTS if full else own)
    for d in BASELINES:
        plan['paper'].setdefault(d, VARIANTS)
    pairs: List[Tuple[str, Design, Scenario]] = []
    for plant, designs in plan.items():
        for d, vs in designs.items():
            pairs += [(plant, d, variant_scenario(v, plant)) for v in vs]
    limited = load_scenario('lip_u2_limited')
    pairs += [('limited', d, limited) for d in LIMITED_DESIGNS]
    if progress:
        progress(f'matrix: {len(pairs)} runs and their healthy twins, one batch')
    run_designs(pairs, keep=keep, result=result, windows=windows, window_keys=window_keys)
    result.seconds = time.perf_counter() - t0
    return result


def claim_variants(claim: Claim) -> List[Variant]:
    """Return the variants of :data:`VARIANTS` that test ``claim``."""
    return [v for v in VARIANTS if v.scenario == claim.scenario]


__all__ = ['AFSMC', 'BASELINES', 'CLAIMS', 'Design', 'HELD', 'LQI', 'LQR', 'LQR_PLANT',
           'LQR_VOLTS', 'MatrixResult', 'READINGS', 'Reading', 'VARIANTS', 'Variant',
           'claim_variants', 'default_variant', 'run_designs', 'run_matrix',
           'variant_scenario', 'vary']
