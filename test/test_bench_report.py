"""``make bench`` keeps every section of docs/performance.md whole when it rewrites one."""

import pathlib
import runpy

REPORT = runpy.run_path(str(pathlib.Path(__file__).resolve().parents[1] / 'bench' / 'report.py'))


def test_a_heading_inside_a_benchmark_output_does_not_split_its_section():
    names = [b[0] for b in REPORT['BENCHES']]
    doc = ('# Performance\n\n## realtime\nThe loop.\n\n```\n# realtime graph\n\n'
           '## afsmc loop(s) + recorder(s), run 1\nfresh 98 %\n```\n\n'
           '## realtime-both\nBoth.\n\n```\n## both loops, run 1\nfresh 80 %\n```\n\n'
           '## sweep\nSweep.\n')
    got = REPORT['split_sections'](doc, names)
    assert list(got) == ['realtime', 'realtime-both', 'sweep']
    assert 'fresh 98 %\n```' in got['realtime'] and 'run 1' in got['realtime']
    assert got['realtime-both'].count('```') == 2


def test_the_committed_document_has_every_section_and_closes_every_fence():
    doc = (pathlib.Path(__file__).resolve().parents[1] / 'docs' / 'performance.md').read_text()
    names = [b[0] for b in REPORT['BENCHES']]
    got = REPORT['split_sections'](doc, names)
    assert list(got) == names
    for name, body in got.items():
        assert body.count('```') % 2 == 0 and body.count('```') >= 2, name
