"""The source's git revision: one function, asked by the bags, the reports and campaigns."""

import ast
import pathlib
import subprocess

import pytest

from hover_afsmc import revision

PACKAGE = pathlib.Path(revision.__file__).resolve().parent


def test_only_the_revision_module_runs_git_and_it_imports_nothing_of_the_package():
    runs_git = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob('*.py')
                      if "'git'" in p.read_text())
    assert runs_git == ['revision.py']
    tree = ast.parse((PACKAGE / 'revision.py').read_text())
    imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    assert imported == {'pathlib', 'subprocess'}


def test_without_git_there_is_no_revision_and_nothing_fails(monkeypatch):
    def no_git(*args, **kwargs):
        raise FileNotFoundError('git')
    monkeypatch.setattr(subprocess, 'run', no_git)
    assert revision.source_revision() == '' and revision.uncommitted_changes() is False


# slow: it asks git (a process).
@pytest.mark.slow
def test_the_revision_is_the_checkouts_and_every_record_names_the_same():
    from hover_afsmc.analysis.provenance import provenance
    from hover_afsmc.campaign import store
    from hover_afsmc.revision import source_revision
    head = subprocess.run(['git', 'rev-parse', 'HEAD'], capture_output=True, text=True,
                          cwd=PACKAGE)
    if head.returncode != 0:
        pytest.skip('the package source is not a git checkout')
    rev = revision.source_revision()
    assert rev == head.stdout.strip() and len(rev) == 40
    assert source_revision() == store.commit() == rev
    assert provenance()['commit'].split()[0] == rev
