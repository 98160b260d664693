"""The paper's claims for any registered controller: in the AFSMC's place, and as a baseline.

``compare_runs --controllers afsmc,lqr,mine`` judges every claim of the paper
(:data:`~hover_afsmc.analysis.claims.CLAIMS`) on each pair of :func:`pairs_of`: the paper's
own (AFSMC against the LQR of (44)), each other controller in the AFSMC's place against
the LQR, and the AFSMC against it as the baseline.  On both rigs (the ideal rig and the
hardware rig of ``config/rigs/hardware.yaml``, the ``paper`` plant), and on the ideal rig
over every fault size of the interpretation matrix (:data:`~hover_afsmc.analysis.matrix.
VARIANTS`).  The phase margins come from the controller's small-signal model; a
controller without one has none ("no linear model given").
"""

from dataclasses import dataclass, replace
import hashlib
import inspect
import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

from hover_afsmc.analysis import matrix as mx
from hover_afsmc.analysis import rigs
from hover_afsmc.analysis.cache import Job
from hover_afsmc.analysis.claims import Claim, CLAIMS, judge, Verdict
from hover_afsmc.analysis.tables import header, row
from hover_afsmc.core import linear
from hover_afsmc.core.controllers import controller_class, make_controller, PAPER_PAIR

#: The designs the tables name the built-ins by (the matrix's labels).
_BUILTIN_DESIGNS = {'afsmc': mx.AFSMC, 'lqr': mx.LQR, 'lqi': mx.LQI}
#: The plant the pairs are judged on (the scenario files' constants).
PLANT = 'paper'


def design_of(name: str) -> mx.Design:
    """Return the design a controller runs as: the matrix's for a built-in, else its name."""
    return _BUILTIN_DESIGNS.get(name) or mx.Design(name, name)


@dataclass(frozen=True)
class Pair:
    """A subject and a baseline, and how the pair stands to the paper's."""

    subject: str
    baseline: str
    how: str

    @property
    def designs(self) -> Tuple[mx.Design, mx.Design]:
        """Return the two designs, subject first."""
        return design_of(self.subject), design_of(self.baseline)

    @property
    def title(self) -> str:
        """Return e.g. ``mine against LQR (44)``."""
        s, b = self.designs
        return f'{s.label} against {b.label}'


def pairs_of(names: Sequence[str]) -> List[Pair]:
    """Return the pairs judged for ``names``: the paper's, then each other controller's two.

    A controller other than the paper's two takes the AFSMC's place against the LQR, and
    is the baseline of the AFSMC.
    """
    subject, baseline = PAPER_PAIR
    out = [Pair(subject, baseline, "the paper's")]
    for n in names:
        if n not in PAPER_PAIR:
            out += [Pair(n, baseline, "in the AFSMC's place"),
                    Pair(subject, n, 'as the baseline')]
    return out


def _code_of(name: str) -> str:
    """Return a hash of the module that defines controller ``name`` (part of a cache key)."""
    cls = controller_class(name)
    try:
        text = inspect.getsource(inspect.getmodule(cls))     # type: ignore[arg-type]
    except (OSError, TypeError):
        text = f'{cls.__module__}.{cls.__qualname__}'
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class PairResults:
    """The runs of the pairs' designs: the ideal rig's matrix, and the hardware rig."""

    ideal: mx.MatrixResult
    hardware: mx.MatrixResult
    names: Tuple[str, ...]
    full: bool

    def verdict(self, pair: Pair, claim: Claim, hardware: bool) -> Verdict:
        """Judge ``claim`` on ``pair`` at the scenario file's fault size, on one rig."""
        var = mx.default_variant(claim.scenario)
        if hardware:
            res, plant = self.hardware, rigs.HARDWARE.label(PLANT)
            resolution = rigs.HARDWARE.resolution
        else:
            res, plant, resolution = self.ideal, PLANT, 0.0
        s, b = pair.designs
        return judge(claim, res.row(plant, s, var), res.row(plant, b, var),
                     (s.label, b.label), resolution=resolution)


def pair_jobs(names: Sequence[str], duration: Optional[float] = None) -> List[Job]:
    """Return the jobs that run every design of :func:`pairs_of` on both rigs.

    Two independent batches, for :meth:`~hover_afsmc.analysis.cache.Cache.get_all` (the
    report runs them among the rig jobs); :func:`pair_results` takes their results.  The
    ideal rig: every variant of the interpretation matrix (the claims' scenarios at every
    fault size), unless ``duration`` (s) shortens the runs (then the claims' scenarios at
    their files' sizes only).  The hardware rig: the claims' scenarios.
    """
    designs = tuple(dict.fromkeys(d for p in pairs_of(names) for d in p.designs))
    spec = (tuple(d.label for d in designs), duration, PLANT,
            tuple(_code_of(d.controller) for d in designs))
    what = f'your controllers: {len(designs)} designs on the'
    return [('your-controllers', ('ideal',) + spec, _ideal_runs, (designs, duration),
             f'{what} ideal rig, one batch'),
            ('your-controllers', ('hardware',) + spec, rigs.run_case,
             (replace(rigs.HARDWARE, duration=duration), designs, (PLANT,)),
             f'{what} hardware rig, one batch')]


def pair_results(names: Sequence[str], duration: Optional[float],
                 results: Sequence[mx.MatrixResult]) -> PairResults:
    """Return the :class:`PairResults` of the results of :func:`pair_jobs`, in its order."""
    ideal, hardware = results
    return PairResults(ideal, hardware, tuple(names), duration is None)


def _ideal_runs(designs: Sequence[mx.Design], duration: Optional[float]) -> mx.MatrixResult:
    """Run ``designs`` on the ideal rig (the ``paper`` plant), one batch.

    Every variant of the interpretation matrix; with ``duration`` (s), the claims'
    scenarios at their files' sizes in runs of that length.
    """
    if duration is None:
        return mx.run_designs([(PLANT, d, mx.variant_scenario(v, PLANT))
                               for d in designs for v in mx.VARIANTS])
    return rigs.run_case(replace(rigs.IDEAL, duration=duration), designs, (PLANT,))


def _pm(m: linear.Margins) -> str:
    return '∞' if math.isinf(m.phase_margin) else f'{m.phase_margin:.1f}'


def margin_cell(ctrl: Any, parts: linear.LoopParts) -> str:
    """Return ``max abs(z), PM roll / yaw`` of a controller's loop, or "no linear model given"."""
    try:
        _, max_z = linear.rig_loop_poles(ctrl, parts)
        ms = linear.axis_margins(ctrl, parts)
    except linear.NoLinearModel:
        return linear.NO_LINEAR_MODEL
    z = f'{max_z:.4f}'
    return f'{"**" + z + "**" if max_z >= 1.0 else z}, {_pm(ms[0])} / {_pm(ms[2])}'


def margins_markdown(names: Sequence[str]) -> str:
    """Phase margins roll / yaw (deg) of each controller's linear loop at rest, both rigs.

    From its small-signal model (:meth:`~hover_afsmc.core.controllers.Controller.
    small_signal`), designed as each rig runs it (the ideal rig's defaults; on the
    hardware rig with the settings of ``config/rigs/hardware.yaml``), on the ``paper``
    plant, through the rig's stages at rest.  A controller without a model: "no linear
    model given".
    """
    cases = (rigs.IDEAL, rigs.HARDWARE)
    lines = header(['controller'] + [f'{c.key} rig: max abs(z), PM roll / yaw (deg)'
                                     for c in cases])
    for name in names:
        cells = []
        for case in cases:
            sc = case.scenario('normal')
            ctrl: Any = make_controller(name, sc.model(name), sc.sim.dt,
                                        sc.controller_params(name))
            cells.append(margin_cell(ctrl, linear.LoopParts.of_rig(sc.rig_model(name),
                                                                   sc.sim.dt)))
        lines.append(row([design_of(name).label] + cells))
    return '\n'.join(lines)


def claims_rows(result: PairResults, bag_rows: Sequence[Dict[str, Any]] = ()
                ) -> List[Tuple[Claim, List[Tuple[Pair, Verdict, Verdict]]]]:
    """Each claim with, per pair, its verdicts on the ideal rig and the hardware rig.

    The ideal rig's verdict comes from full-length recorded runs of both controllers
    where ``bag_rows`` has them (source ``bags``), else from the offline runs.
    """
    by = {(r['scenario'], r['controller']): r for r in bag_rows
          if r.get('full') and r.get('rig', 'ideal') == 'ideal'}
    out = []
    for claim in CLAIMS:
        per = []
        for pair in pairs_of(result.names):
            s = by.get((claim.scenario, pair.subject))
            b = by.get((claim.scenario, pair.baseline))
            if s and b:
                sd, bd = pair.designs
                ideal = judge(claim, s, b, (sd.label, bd.label))
                ideal.source = 'bags'
            else:
                ideal = result.verdict(pair, claim, False)
                ideal.source = 'offline'
            per.append((pair, ideal, result.verdict(pair, claim, True)))
        out.append((claim, per))
    return out


__all__ = ['claims_rows', 'design_of', 'margin_cell', 'margins_markdown', 'Pair', 'PairResults',
           'pair_jobs', 'pair_results', 'pairs_of']
