"""The paper's claims, stated as tests on measured metrics, with verdicts and numbers.

A claim compares the AFSMC (the subject) with a baseline (the paper's LQR unless said
otherwise) on one scenario.  Every test uses the one band of the metrics,
:data:`hover_afsmc.core.metrics.BAND` (0.1 deg), on the settled error (1 s after each
reference step left out):

- "tracks" / "keeps tracking": the worst axis's settled RMS error is below the band;
- "cannot track" / "falls with obvious tracking errors": the baseline's is at least the
  band and more than twice the subject's.

A verdict is ``supported``, ``not supported`` or ``not testable here`` (the scenario cannot
show the difference the claim is about).  The peak transient deviations from the same
controller's healthy run are reported beside the settled RMS, never folded into the test.

On the bench the angles are known to one encoder count (:data:`ENCODER_COUNT`, 0.044 deg).
Two settled RMS errors closer than that are reported as "within one encoder count", never
as a win for either.  With ``resolution`` (rad) given, as the hardware rig's verdicts are,
a verdict whose deciding comparisons all pass or fail by less than it is ``not decidable
on the bench``: each test of a claim is a margin (the band minus the RMS for "tracks"; the
baseline minus the band, and minus twice the subject, for "falls"), and a verdict stands
only if a margin that decides it is at least one count.  ``resolution = 0`` (the default,
and the ideal rig's) keeps the exact tests above.
"""

from dataclasses import dataclass, field
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from hover_afsmc.analysis.tables import deg, num, worst
from hover_afsmc.core.metrics import BAND

SUPPORTED = 'supported'
NOT_SUPPORTED = 'not supported'
NOT_TESTABLE = 'not testable here'
NOT_DECIDABLE = 'not decidable on the bench'
#: A verdict as the reports' tables show it.
SYMBOL = {SUPPORTED: '✓', NOT_SUPPORTED: '✗', NOT_TESTABLE: '–', NOT_DECIDABLE: '–?'}

#: One count of the Hover's encoders (rad): 2 pi / 8192, 0.044 deg.
ENCODER_COUNT: float = 2.0 * math.pi / 8192


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and the scenario that tests it."""

    key: str
    figure: str
    text: str
    scenario: str


CLAIMS = (
    Claim('fig5_track', 'Fig. 5', 'Healthy: both controllers track the reference.', 'normal'),
    Claim('fig5_yaw', 'Fig. 5', 'Healthy: AFSMC tracks yaw almost without error, LQR cannot.',
          'yaw_step'),
    Claim('fig6', 'Fig. 6', 'Loss of effectiveness in u2 at 10 s: AFSMC keeps tracking, LQR '
                            'falls with obvious tracking errors.', 'loe_u2'),
    Claim('fig7', 'Fig. 7', 'Lock-in-place of u2 at 10 s: AFSMC keeps tracking, LQR falls '
                            'with obvious tracking errors.', 'lip_u2'),
    Claim('fig8', 'Fig. 8', 'Loss of effectiveness in u1 at 10 s: AFSMC keeps tracking, LQR '
                            'falls with obvious tracking errors.', 'loe_u1'),
)
CLAIM_BY_KEY = {c.key: c for c in CLAIMS}


@dataclass
class Verdict:
    """A claim, whether the runs support it, the numbers behind the answer.

    ``numbers`` holds, in degrees: ``subject`` and ``baseline`` (the settled RMS the test
    uses, worst axis), ``subject_peak`` and ``baseline_peak`` (the peak transient: the
    deviation from the healthy run for a fault, the settled peak error when healthy).
    ``conditions`` says where the verdict flips, ``on_bench`` the same claim's verdicts on
    the hardware rig, as (where, verdict) pairs (both filled by the report).
    """

    claim: Claim
    verdict: str
    evidence: str
    numbers: Dict[str, float] = field(default_factory=dict)
    conditions: str = ''
    source: str = ''
    on_bench: List[Tuple[str, 'Verdict']] = field(default_factory=list)

    @property
    def figure(self) -> str:
        """Return the figure of the claim, e.g. ``Fig. 6``."""
        return self.claim.figure


def _deg(v: Optional[float]) -> str:
    """Format an angle (rad) in degrees, with its unit, as the evidence lines give it."""
    return deg(v, '°')


class _Test:
    """The conditions of a verdict, each a margin (rad) that passes when positive.

    ``add(text, margin, strict)``: passes when ``margin > 0`` (``>= 0`` if not strict);
    ``forced`` conditions (a diverged run) decide whatever the resolution.
    """

    def __init__(self) -> None:
        self.items: List[Tuple[str, float, bool, bool]] = []

    def add(self, text: str, margin: float, strict: bool = True, forced: bool = False
            ) -> bool:
        ok = margin > 0.0 if strict else margin >= 0.0
        self.items.append((text, margin, ok, forced))
        return ok

    def decidable(self, resolution: float) -> bool:
        """Tell whether the outcome holds by at least ``resolution`` in a deciding margin."""
        if resolution <= 0.0:
            return True
        failed = [it for it in self.items if not it[2]]
        if not failed:       # supported: every margin must clear the resolution
            return all(forced or abs(m) >= resolution for _, m, _, forced in self.items)
        return any(forced or math.isnan(m) or abs(m) >= resolution
                   for _, m, _, forced in failed)

    def close(self, resolution: float) -> List[str]:
        """Return the tests whose margin is below ``resolution`` (rad)."""
        return [t for t, m, _, forced in self.items
                if not forced and not math.isnan(m) and abs(m) < resolution]


def _tracks(test: _Test, name: str, v: float, band: float) -> bool:
    return test.add(f'{name} below the band', band - v)


def _falls(test: _Test, name: str, baseline: float, subject: float, band: float) -> bool:
    a = test.add(f'{name} at least the band', baseline - band, strict=False)
    b = test.add(f'{name} above twice the subject', baseline - 2.0 * subject)
    return a and b


def count_note(s: float, b: float) -> str:
    """Return ``'; within one encoder count'`` when two RMS errors differ by less (rad)."""
    if math.isnan(s) or math.isnan(b) or abs(s - b) >= ENCODER_COUNT:
        return ''
    return (f'; the two differ by {math.degrees(abs(s - b)):.3f}°, within one encoder count '
            f'({math.degrees(ENCODER_COUNT):.3f}°): no win for either')


def judge(claim: Claim, subject: Optional[Mapping[str, Any]],
          baseline: Optional[Mapping[str, Any]],
          names: Tuple[str, str] = ('AFSMC', 'LQR'), band: float = BAND,
          resolution: float = 0.0) -> Verdict:
    """Test ``claim`` on the metrics rows (:func:`~hover_afsmc.core.metrics.run_metrics`).

    Parameters
    ----------
    claim : Claim
    subject, baseline : dict or None
        Rows of the AFSMC and of the baseline on ``claim.scenario`` (for a fault claim,
        computed against their own healthy runs).
    names : (str, str)
        How the evidence names them.
    band : float
        The tolerance band (rad), :data:`~hover_afsmc.core.metrics.BAND` by default.
    resolution : float
        What the angles are known to (rad): 0 (exact, the ideal rig), or one encoder count
        (:data:`ENCODER_COUNT`) on the bench (module docstring).

    """
    sn, bn = names
    if subject is None or baseline is None:
        return Verdict(claim, NOT_TESTABLE, f'no run of {claim.scenario} with both controllers')
    diverged = [n for n, r in ((sn, subject), (bn, baseline)) if r['exit_reason'] != 'completed']
    test = _Test()
    if claim.key == 'fig5_track':
        s, sa = worst(subject, 'settled_rms_all')
        b, ba = worst(baseline, 'settled_rms_all')
        sp, _ = worst(subject, 'settled_peak_all')
        bp, _ = worst(baseline, 'settled_peak_all')
        if diverged:
            test.add('a run diverged', -1.0, forced=True)
        ok = not diverged and _tracks(test, sn, s, band) & _tracks(test, bn, b, band)
        ev = (f'settled RMS error (worst axis): {sn} {_deg(s)} ({sa}), {bn} {_deg(b)} ({ba}); '
              f'settled peak: {sn} {_deg(sp)}, {bn} {_deg(bp)}{count_note(s, b)}')
    elif claim.key == 'fig5_yaw':
        if max(subject.get('ref_peak_yaw', 0.0), baseline.get('ref_peak_yaw', 0.0)) == 0.0:
            peaks = (_deg(subject['peak_all_yaw']), _deg(baseline['peak_all_yaw']))
            return Verdict(claim, NOT_TESTABLE,
                           f'the yaw reference is 0 and max |psi| is {peaks[0]} ({sn}), '
                           f'{peaks[1]} ({bn}): with J_phi = J_theta and L L^- = I, '
                           'psi = dpsi = 0 is invariant',
                           {'subject': subject['settled_rms_all_yaw'],
                            'baseline': baseline['settled_rms_all_yaw']})
        s, b = subject['settled_rms_all_yaw'], baseline['settled_rms_all_yaw']
        sp, bp = subject['settled_peak_all_yaw'], baseline['settled_peak_all_yaw']
        if diverged:
            test.add('a run diverged', -1.0, forced=True)
        ok = not diverged and _tracks(test, sn, s, band) & _falls(test, bn, b, s, band)
        ev = (f'settled yaw RMS error: {sn} {_deg(s)}, {bn} {_deg(b)}; settled yaw peak: '
              f'{sn} {_deg(sp)}, {bn} {_deg(bp)}; yaw RMS with the steps: '
              f'{sn} {_deg(subject["rms_all_yaw"])}, {bn} {_deg(baseline["rms_all_yaw"])}'
              f'{count_note(s, b)}')
    else:
        s, sa = worst(subject, 'settled_rms_post')
        b, ba = worst(baseline, 'settled_rms_post')
        sp, spa = worst(subject, 'dev_peak')
        bp, bpa = worst(baseline, 'dev_peak')
        if math.isnan(s) or math.isnan(b):
            return Verdict(claim, NOT_TESTABLE, 'the runs end before the fault has settled')
        if sn in diverged:
            keeps = test.add(f'{sn} diverged', -1.0, forced=True)
        else:
            keeps = _tracks(test, sn, s, band)
        if bn in diverged:
            falls = test.add(f'{bn} diverged', 1.0, forced=True)
        else:
            falls = _falls(test, bn, b, s, band)
        ok = keeps and falls
        why = '' if ok else (f': {sn} does not keep tracking' if not keeps else
                             f': {bn} does not fall')
        if math.isnan(sp) and math.isnan(bp):
            peak_text = ('peak deviation from the healthy run: none, no healthy run to '
                         'compare with')
        else:
            peak_text = (f'peak deviation from the healthy run: {sn} {_deg(sp)} ({spa}), {bn} '
                         f'{_deg(bp)} ({bpa}); recovery: {sn} {fmt_recovery(subject)}, '
                         f'{bn} {fmt_recovery(baseline)}')
        ev = (f'settled RMS after the fault (worst axis): {sn} {_deg(s)} ({sa}), {bn} '
              f'{_deg(b)} ({ba}){why}; {peak_text}{count_note(s, b)}')
    if diverged:
        ev = f'{" and ".join(diverged)} diverged; ' + ev
    verdict = SUPPORTED if ok else NOT_SUPPORTED
    if not test.decidable(resolution):
        verdict = NOT_DECIDABLE
        ev += (f'; {SUPPORTED if ok else NOT_SUPPORTED} by less than one encoder count in: '
               + ', '.join(test.close(resolution)))
    return Verdict(claim, verdict, ev,
                   {'subject': s, 'baseline': b, 'subject_peak': sp, 'baseline_peak': bp})


def evaluate(rows: Sequence[Mapping[str, Any]], subject: str = 'afsmc', baseline: str = 'lqr',
             names: Tuple[str, str] = ('AFSMC', 'LQR')) -> List[Verdict]:
    """Judge every claim of :data:`CLAIMS` on metrics rows of several runs.

    The yaw claim uses ``yaw_step`` when present, else ``normal`` (not testable there).
    """
    by = {(r['scenario'], r['controller']): r for r in rows}
    out: List[Verdict] = []
    for claim in CLAIMS:
        scen = claim.scenario
        if claim.key == 'fig5_yaw' and (scen, subject) not in by:
            scen = 'normal'
        out.append(judge(claim, by.get((scen, subject)), by.get((scen, baseline)), names))
    return out


def fmt_recovery(row: Mapping[str, Any]) -> str:
    """Format a row's recovery time: ``1.23 s``, ``never`` or ``-``."""
    return num(row.get('recovery_time'), '.2f', ' s')
