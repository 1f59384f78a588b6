"""
The ``design`` executable as users run it: worker processes, a local Ray runtime, kills.

Ray's runtime listens on 127.0.0.1 only (checked here); every study is small.
"""
import csv
import json
import os
import signal
import subprocess
import sys

from asoc_ros.design.trial import METRIC_COLUMNS
from conftest import REPO, wait_for
import pytest

pytestmark = pytest.mark.e2e

#: The issue's command, as the acceptance test runs it.
RAY_STUDY = ['--ratios', '1.5,2.0,2.5', '--sigmas-cm', '0,3', '--seeds', '2']
#: A short square (1.5 m sides) for the kill tests: 12 trials of about 0.7 s each.
SHORT = ['--ratios', '1.5,2.0,2.5', '--sigmas-cm', '0,3', '--seeds', '2', '--side-m', '1.5']


def design(*args, **kwargs):
    env = dict(os.environ, PYTHONPATH=str(REPO), RAY_USAGE_STATS_ENABLED='0')
    return subprocess.Popen([sys.executable, '-m', 'asoc_ros.executables', 'design', *args],
                            cwd=kwargs.pop('cwd', REPO), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def finish(process, timeout=240):
    out, err = process.communicate(timeout=timeout)
    return process.returncode, out, err


def stored(path):
    if not path.exists():
        return []
    return [r for r in csv.DictReader(open(path)) if r.get('wall_s') is not None]


@pytest.fixture(scope='module')
def ray_run(tmp_path_factory):
    store = tmp_path_factory.mktemp('ray') / 'study.csv'
    code, out, err = finish(design(*RAY_STUDY, '--backend', 'ray', '--workers', '2', '--json',
                                   '--store', str(store)))
    assert code == 0, err[-3000:]
    return store, json.loads(out), err


def test_the_ray_study_prints_its_rows(ray_run):
    _, rows, err = ray_run
    assert 'ray: 2 CPUs ready' in err
    assert len(rows) == 12 and all(r['status'] == 'ok' for r in rows)
    need = {'l_split_over_l_offset', 'num_modules', 'sigma_cm', 'seed', 'rms_pct_body',
            'isotropy'}
    assert need <= set(rows[0])
    assert sorted({(r['l_split_over_l_offset'], r['sigma_cm'], r['seed']) for r in rows}) == \
        [(q, s, k) for q in (1.5, 2.0, 2.5) for s in (0.0, 3.0) for k in (0, 1)]
    flat = [r for r in rows if r['sigma_cm'] == 0.0]
    best = max(flat, key=lambda r: r['isotropy'])
    assert best['l_split_over_l_offset'] == 2.0 and best['isotropy'] > 0.99
    assert all(0.0 < r['rms_pct_body'] < 40.0 for r in rows)


def test_local_processes_give_the_same_numbers_as_ray(ray_run, tmp_path):
    ray_store, ray_rows, _ = ray_run
    store = tmp_path / 'local.csv'
    code, out, err = finish(design(*RAY_STUDY, '--workers', '2', '--json', '--no-plots',
                                   '--store', str(store)))
    assert code == 0, err[-3000:]
    local = {r['key']: r for r in stored(store)}
    remote = {r['key']: r for r in stored(ray_store)}
    assert set(local) == set(remote) and len(local) == 12
    for key, row in local.items():
        assert {m: row[m] for m in METRIC_COLUMNS} == {m: remote[key][m] for m in METRIC_COLUMNS}


def _interrupt_and_resume(tmp_path, backend, sig):
    store = tmp_path / f'{backend}.csv'
    first = design(*SHORT, '--backend', backend, '--workers', '2', '--no-plots', '--store',
                   str(store))
    assert wait_for(lambda: len(stored(store)) >= 3 or first.poll() is not None, 180.0)
    os.kill(first.pid, sig)
    code, _, err = finish(first, timeout=60)  # its workers must not hold the pipes open
    kept = stored(store)
    assert 3 <= len(kept) < 12, err[-2000:]
    if sig == signal.SIGINT:
        assert code == 130 and 'run the same command again to resume' in err, err[-2000:]
    else:
        assert code == -signal.SIGKILL
    code, out, err = finish(design(*SHORT, '--backend', backend, '--workers', '2',
                                   '--no-plots', '--store', str(store), '--json'))
    assert code == 0, err[-3000:]
    rows = stored(store)
    keys = [r['key'] for r in rows]
    assert len(keys) == len(set(keys)) == 12  # nothing ran twice
    assert f'{len(kept)} stored before, {12 - len(kept)} run now' in err
    assert len(json.loads(out)) == 12


def test_ctrl_c_on_ray_keeps_what_finished_and_the_rerun_resumes(tmp_path):
    _interrupt_and_resume(tmp_path, 'ray', signal.SIGINT)


def test_a_killed_local_study_resumes_without_repeating_points(tmp_path):
    _interrupt_and_resume(tmp_path, 'local', signal.SIGKILL)


def test_the_local_ray_runtime_listens_on_loopback_only(tmp_path):
    code = (
        'import subprocess\n'
        'from asoc_ros.design.backends import make_backend\n'
        'backend = make_backend("ray", 1)\n'
        'print(subprocess.run(["ss", "-H", "-ltnu"], capture_output=True, text=True).stdout)\n'
        'backend.close()\n')
    env = dict(os.environ, PYTHONPATH=str(REPO), RAY_USAGE_STATS_ENABLED='0')
    before = subprocess.run(['ss', '-H', '-ltnu'], capture_output=True, text=True).stdout
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         env=env, timeout=120, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]

    def addresses(text):
        return {line.split()[4] for line in text.splitlines() if line.strip()}
    local = addresses(out.stdout) - addresses(before)
    assert local, out.stdout  # Ray's servers were seen
    loopback = ('127.0.0.1:', '[::1]:', '[::ffff:127.0.0.1]:')
    assert all(a.startswith(loopback) for a in local), local
