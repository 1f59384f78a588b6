"""Design studies without worker processes: points, keys, the store, faults, summary, plots."""
import csv
import dataclasses
import errno
import json
import logging
import os
import signal

from asoc_ros import code_version as versions
from asoc_ros.design import cli, store as store_module, trial as trial_module
from asoc_ros.design.plots import pareto_front, write_plots
from asoc_ros.design.store import ResultStore, StoreError
from asoc_ros.design.study import flag_study, load_study, RATIO, Study, TrialSettings
from asoc_ros.design.summary import best_ratios, cells, markdown, other_axes
from asoc_ros.design.trial import COLUMNS, run_point
from asoc_ros.robot_description import load_robot_description
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def fake_score(calls):
    """Return a stand-in for trial.score: instant, deterministic, counts its calls."""
    def score(robot, trial):
        calls.append((robot.split_offset_ratio, trial.sigma_cm, trial.seed))
        if trial.sigma_cm == 3.0 and trial.seed == 1:
            raise RuntimeError('robot left the height field')
        rms = 5.0 + abs(robot.split_offset_ratio - 2.2) + trial.sigma_cm + 0.1 * trial.seed
        return dict.fromkeys(trial_module.METRIC_COLUMNS, 1.0) | {
            'rms_pct_body': rms, 'isotropy': 1.0 - abs(robot.split_offset_ratio - 2.0) / 4,
            'peak_wheel_torque': 2.0 + robot.split_offset_ratio}
    return score


def test_grid_crosses_axes_and_the_ratio_sets_l_split():
    study = flag_study('g', ratios=(1.5, 2.5), modules=(3, 4), seeds=2)
    points = study.points()
    assert len(points) == 8
    base = load_robot_description()
    for p in points:
        assert p.robot.l_offset == base.l_offset
        assert p.robot.l_split == pytest.approx(dict(p.axes)[RATIO] * base.l_offset)
        assert p.robot.num_modules == dict(p.axes)['num_modules']
    assert len({p.key for p in points}) == 8
    held = flag_study('h', ratios=(1.6, 2.5), ratio_holds='l_split').points()
    assert [p.robot.l_split for p in held] == [base.l_split] * 2
    assert [p.robot.split_offset_ratio for p in held] == pytest.approx([1.6, 2.5])
    assert [dict(p.axes)['seed'] for p in points[:2]] == [0, 1]


def test_every_robot_is_validated_before_any_trial(tmp_path, monkeypatch, caplog):
    with pytest.raises(ValueError, match=r'point 3 .*num_modules=1.*num_modules must be >= 2'):
        flag_study('bad', ratios=(2.0,), modules=(3, 4, 1)).points()
    with pytest.raises(ValueError, match='unknown axis wheel_count'):
        Study('bad', grid=(('wheel_count', (3,)),))
    with pytest.raises(ValueError, match='not both'):
        Study('bad', grid=((RATIO, (2.0,)), ('l_split', (0.2,))))
    with pytest.raises(ValueError, match='not both'):
        Study('bad', grid=((RATIO, (2.0,)), ('l_offset', (0.2,))), ratio_holds='l_split')
    with pytest.raises(ValueError, match='side_m and speed > 0'):
        TrialSettings(speed=0.0)
    calls = []
    monkeypatch.setattr(trial_module, 'score', fake_score(calls))
    store = tmp_path / 'bad.csv'
    assert cli.main(['--modules', '4,1', '--backend', 'inline', '--store', str(store)]) == 2
    assert calls == [] and not store.exists()
    assert 'invalid study' in caplog.text and 'num_modules must be >= 2' in caplog.text


def test_study_yaml_with_a_random_sample(tmp_path):
    path = tmp_path / 'study.yaml'
    path.write_text('name: sampled\nrobot: {wheel_radius: 0.12}\ntrial: {side_m: 2.0}\n'
                    'grid: {sigma_cm: [0, 4.5]}\nseeds: 2\nrandom:\n  count: 5\n  seed: 3\n'
                    '  ranges: {l_split_over_l_offset: [1.0, 4.0], num_modules: [3, 6]}\n')
    study = load_study(path)
    points = study.points()
    assert study.name == 'sampled' and len(points) == 5 * 2 * 2
    assert all(p.robot.wheel_radius == 0.12 and p.trial.side_m == 2.0 for p in points)
    ratios = [p.robot.split_offset_ratio for p in points]
    assert 1.0 <= min(ratios) and max(ratios) <= 4.0 and len(set(np.round(ratios, 9))) == 5
    assert {p.robot.num_modules for p in points} <= {3, 4, 5, 6}
    assert [p.key for p in load_study(path).points()] == [p.key for p in points]
    path.write_text('name: x\ngrid: {sigma_cm: [0]}\nsamples: 3\n')
    with pytest.raises(ValueError, match='unknown key.*samples'):
        load_study(path)


def test_key_covers_every_parameter_and_the_code_version():
    point = flag_study('k', ratios=(2.0,)).points()[0]
    same = flag_study('other name', ratios=(2.0,)).points()[0]
    assert point.key == same.key  # the study's name is not a parameter
    moved = dataclasses.replace(point, robot=dataclasses.replace(point.robot, mass=22.5))
    newer = dataclasses.replace(point, version='0' * 12)
    slower = dataclasses.replace(point, trial=dataclasses.replace(point.trial, speed=1.0))
    assert len({point.key, moved.key, newer.key, slower.key}) == 4


def test_code_version_follows_the_trial_imports(tmp_path):
    names = {p.relative_to(versions.PACKAGE_DIR).as_posix() for p in versions.source_files()}
    assert {'closed_loop.py', 'sim/world.py', 'kinematics.py', 'module_kinematics.py',
            'design/trial.py'} <= names
    assert not any(n.startswith(('nodes/', 'bag/')) for n in names)
    root = tmp_path / 'pkg'
    root.mkdir()
    (root / '__init__.py').write_text('')
    (root / 'a.py').write_text('from pkg.b import f\n')
    (root / 'b.py').write_text('def f():\n    return 1\n')
    (root / 'c.py').write_text('x = 1\n')
    files = versions.source_files('pkg.a', root)
    assert [f.name for f in files] == ['a.py', 'b.py']
    before = versions.hash_files(files, root)
    (root / 'c.py').write_text('x = 2\n')
    assert versions.hash_files(versions.source_files('pkg.a', root), root) == before
    (root / 'b.py').write_text('def f():\n    """Say one."""\n    return (  # the answer\n'
                               '        1)\n')
    assert versions.hash_files(versions.source_files('pkg.a', root), root) == before
    (root / 'b.py').write_text('def f():\n    return 2\n')
    assert versions.hash_files(versions.source_files('pkg.a', root), root) != before


def _row(key, **values):
    row = dict.fromkeys(COLUMNS, '')
    row.update(key=key, version='v', status='ok', num_modules=4, seed=0, rms_pct_body=5.0)
    row.update(values)
    return row


def test_store_keeps_rows_and_drops_a_row_cut_by_a_kill(tmp_path, caplog):
    path = tmp_path / 'results.csv'
    store = ResultStore(path)
    store.append(_row('a'))
    store.append(_row('b', status='failed', error='boom'))
    with open(path, 'a') as stream:
        stream.write('c,v,ok,,1.5,4')  # a kill in the middle of a write
    caplog.set_level(logging.WARNING)
    again = ResultStore(path)
    assert 'dropped a partial last row' in caplog.text
    assert set(again.done()) == {'a', 'b'} and set(again.done(retry_failed=True)) == {'a'}
    assert again.rows[0]['num_modules'] == 4 and again.rows[0]['rms_pct_body'] == 5.0
    again.append(_row('c'))
    rows = list(csv.DictReader(open(path)))
    assert [r['key'] for r in rows] == ['a', 'b', 'c']
    path.write_text('key,status\nx,ok\n')
    with pytest.raises(StoreError, match='other columns'):
        ResultStore(path)


def test_a_failed_trial_is_recorded_and_the_study_goes_on_and_resumes(
        tmp_path, monkeypatch, capsys):
    calls = []
    monkeypatch.setattr(trial_module, 'score', fake_score(calls))
    store = tmp_path / 's.csv'
    args = ['--ratios', '1.5,2.0,2.5', '--sigmas-cm', '0,3', '--seeds', '2', '--backend',
            'inline', '--store', str(store), '--json', '--no-plots']
    assert cli.main(args) == 3  # some trials failed
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 12 and len(calls) == 12
    failed = [r for r in rows if r['status'] == 'failed']
    assert len(failed) == 3 and all('robot left the height field' in r['error'] for r in failed)
    assert {r['sigma_cm'] for r in failed} == {3.0} and rows[0]['rms_pct_body'] == 5.7
    summary = json.loads(store.with_suffix('.summary.json').read_text())
    assert summary['ok'] == 9 and len(summary['failed_points']) == 3
    # Again: nothing is repeated; with --retry-failed only the failed points run.
    assert cli.main(args) == 3 and len(calls) == 12
    assert cli.main(args + ['--retry-failed']) == 3 and len(calls) == 15
    assert len(list(csv.DictReader(open(store)))) == 15


def test_ctrl_c_stops_after_the_running_trial_and_keeps_it(tmp_path, monkeypatch, caplog):
    calls = []
    score = fake_score(calls)

    def interrupted(robot, trial):
        if len(calls) == 1:  # Ctrl-C while the second trial runs
            os.kill(os.getpid(), signal.SIGINT)
        return score(robot, trial)
    monkeypatch.setattr(trial_module, 'score', interrupted)
    store = tmp_path / 'stop.csv'
    handler = signal.getsignal(signal.SIGINT)
    assert cli.main(['--ratios', '1.5,2.0,2.5,3.0', '--backend', 'inline', '--store',
                     str(store), '--no-plots']) == 130
    assert signal.getsignal(signal.SIGINT) is handler  # put back
    assert len(calls) == 2 and len(ResultStore(store).done()) == 2  # the running one kept
    assert 'run the same command again to resume' in caplog.text


def test_a_full_disk_is_one_error_and_keeps_the_rows_written(tmp_path, monkeypatch, caplog):
    calls = []
    monkeypatch.setattr(trial_module, 'score', fake_score(calls))
    real_fsync = store_module.os.fsync

    def fsync(fd):
        if len(calls) > 2:
            raise OSError(errno.ENOSPC, 'No space left on device')
        real_fsync(fd)
    monkeypatch.setattr(store_module.os, 'fsync', fsync)
    store = tmp_path / 'full.csv'
    assert cli.main(['--ratios', '1.5,2.0,2.5,3.0', '--backend', 'inline', '--store',
                     str(store), '--no-plots']) == 1
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and 'No space left on device' in errors[0].getMessage()
    monkeypatch.setattr(store_module.os, 'fsync', real_fsync)
    assert len(ResultStore(store).done()) >= 2


def test_a_real_point_is_scored_from_the_ground_truth():
    base = {'side_m': 0.5, 'speed': 1.0}
    iso, off = (flag_study('r', ratios=(r,), trial=TrialSettings(**base)).points()[0]
                for r in (2.0, 1.0))
    row = run_point(iso.payload())
    assert row['status'] == 'ok', row['error']
    assert row['key'] == iso.key and row[RATIO] == 2.0 and row['num_modules'] == 4
    assert row['isotropy'] > 0.99 and row['contact_fraction'] > 0.9
    assert abs(row['isotropy_best_ratio'] - 2.0) <= 0.05  # flat: the paper's optimum
    assert 0.0 < row['rms_pct_body'] < 30.0 and 0.0 < row['slip_rms'] < 0.05
    assert 0.0 < row['rms_wheel_torque'] <= row['peak_wheel_torque'] <= 10.0 + 1e-9
    assert row['peak_wheel_speed'] > 1.0 / 0.1 * 0.5  # at least half the path speed
    other = run_point(off.payload())
    assert other['isotropy'] < row['isotropy'] - 0.1  # ratio 1 is far from isotropic
    assert run_point(iso.payload()) | {'wall_s': 0} == row | {'wall_s': 0}  # deterministic
    broken = run_point({**iso.payload(), 'trial': {'speed': -1.0}})
    assert broken['status'] == 'failed' and 'speed' in broken['error']


def test_the_fixes_noise_is_an_axis_that_reaches_the_trial(tmp_path):
    """Which receiver a robot needs: ``fix_noise`` in a study's grid, a column of its rows."""
    path = tmp_path / 'fixes.yaml'
    path.write_text('name: fixes\ntrial: {side_m: 1.5, sigma_cm: 3.0}\n'
                    'grid: {fix_noise: [0.0, 0.05]}\n')
    exact, coarse = load_study(path).points()
    assert (exact.trial.fix_noise, coarse.trial.fix_noise) == (0.0, 0.05)
    assert exact.key != coarse.key
    rows = [run_point(p.payload()) for p in (exact, coarse)]
    assert [r['status'] for r in rows] == ['ok', 'ok'], rows
    assert [r['fix_noise'] for r in rows] == [0.0, 0.05]
    # The same seed, noisier fixes: the estimate, so the path, moves.
    assert rows[0]['rms_pct_body'] != rows[1]['rms_pct_body']
    with pytest.raises(ValueError, match=r'fix_noise must be in \[0, 10\]'):
        TrialSettings(fix_noise=-0.01)


def test_summary_finds_the_best_ratio_per_cell_and_plots(tmp_path):
    rows = []
    for ratio in (1.5, 2.0, 2.5):
        for seed in (0, 1):
            rows.append({**dict.fromkeys(trial_module.PARAMETER_COLUMNS, 0.0),
                         **dict.fromkeys(trial_module.METRIC_COLUMNS, 1.0),
                         'rms_pct_body': (ratio - 2.5) ** 2 + seed,
                         'isotropy': 1.0 - (ratio - 2.0) ** 2, 'status': 'ok', RATIO: ratio,
                         'num_modules': 4, 'sigma_cm': 4.5, 'seed': seed})
    table = cells(rows)
    assert len(table) == 3 and table[0]['seeds'] == 2 and table[2]['rms_pct_body'] == 0.5
    best, = best_ratios(table)
    assert best['ratio_min_rms'] == 2.5 and best['ratio_max_isotropy'] == 2.0
    # Another axis varied (friction): a best ratio and a table per friction, never the two
    # frictions' cells of one ratio folded into one (the last one won, until 2026-12-24).
    slippery = [{**r, 'friction': 0.5, 'rms_pct_body': 10.0 + (r[RATIO] - 1.5) ** 2}
                for r in rows]
    table = cells(rows + slippery)
    assert other_axes(table) == ['friction']
    low, high = best_ratios(table)
    assert (low['friction'], low['ratio_min_rms']) == (0.0, 2.5)
    assert (high['friction'], high['ratio_min_rms']) == (0.5, 1.5)
    text = markdown(table)
    assert 'sigma = 4.5 cm, friction = 0 (' in text and 'sigma = 4.5 cm, friction = 0.5 (' in text
    assert '| 1.5 | 1.50 ± 0.50 |' in text and '| 1.5 | **10.00 ± 0.00** |' in text
    # The ratio moves l_split with it: not an axis of its own.
    assert other_axes(cells([{**r, 'l_split': r[RATIO] * 0.1} for r in rows])) == []
    # A curve per friction in the plot, labelled so.
    import matplotlib.pyplot as plt
    shown = []
    real_save = plt.Figure.savefig

    def savefig(fig, *args, **kwargs):  # a spy on what the plots draw
        shown.extend(fig.axes[0].get_legend_handles_labels()[1])
        return real_save(fig, *args, **kwargs)
    plt.Figure.savefig = savefig
    try:
        assert (tmp_path / 'ratio.png') in write_plots(rows + slippery, tmp_path)
    finally:
        plt.Figure.savefig = real_save
    assert {'N=4, sigma 4.5 cm, friction = 0', 'N=4, sigma 4.5 cm, friction = 0.5'} <= set(shown)
    front = pareto_front(np.array([[1.0, 5.0], [2.0, 1.0], [3.0, 3.0], [1.5, 4.0]]))
    assert front.tolist() == [0, 3, 1]


def test_plots_are_written(tmp_path):
    rows = [{'status': 'ok', **dict.fromkeys(trial_module.PARAMETER_COLUMNS, 1.0),
             **dict.fromkeys(trial_module.METRIC_COLUMNS, float(i)), RATIO: 1.0 + i % 3,
             'num_modules': 3 + i // 3, 'seed': 0} for i in range(6)]
    paths = write_plots(rows, tmp_path)
    assert sorted(p.name for p in paths) == ['modules.png', 'pareto.png', 'ratio.png']
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_a_failed_design_puts_the_error_axis_on_a_log_scale():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from asoc_ros.design.plots import _log_if_wide
    fig, (wide, narrow) = plt.subplots(1, 2)
    _log_if_wide(wide, [255.8, 3.9, 5.3])  # a ratio of 1 drove off (2026-12-23 study)
    _log_if_wide(narrow, [3.9, 5.3, 7.2])
    assert wide.get_yscale() == 'log' and narrow.get_yscale() == 'linear'
    plt.close(fig)


def test_knowledge_table_pairs_each_seed_with_and_without_terrain(tmp_path):
    """Table IV explained: reductions are per seed, paired; a lone or failed run is left out."""
    from asoc_ros.design.knowledge import markdown, reductions
    path = tmp_path / 'results.csv'
    store = ResultStore(path)
    cells = {(0, True): 4.0, (0, False): 8.0, (1, True): 6.0, (1, False): 8.0, (2, True): 1.0}
    for (seed, terrain), rms in cells.items():
        store.append(_row(f'{seed}{terrain}', seed=seed, terrain=terrain, sigma_cm=4.5,
                          suspension_travel=0.0, imu_yaw=False, absolute_position=True,
                          fix_noise=0.02, rms_pct_body=rms))
        # The same seeds with exact fixes: a row of their own, never paired with the above.
        store.append(_row(f'exact{seed}{terrain}', seed=seed, terrain=terrain, sigma_cm=4.5,
                          suspension_travel=0.0, imu_yaw=False, absolute_position=True,
                          fix_noise=0.0, rms_pct_body=rms / 2 if terrain else rms))
    store.append(_row('failed', status='failed', seed=3, terrain=True, sigma_cm=4.5,
                      suspension_travel=0.0, imu_yaw=False, absolute_position=True,
                      fix_noise=0.02))
    rows = ResultStore(path).rows  # read back: booleans come back as booleans
    assert rows[0]['terrain'] is True and rows[2]['terrain'] is False
    entry, exact = reductions(rows)
    assert entry['seeds'] == 2 and entry['rms_with'] == 5.0 and entry['rms_without'] == 8.0
    assert entry['reduction'] == pytest.approx(0.375) and entry['reduction_std'] == 0.125
    assert (exact['fix_noise'], exact['rms_with'], exact['rms_without']) == (0.0, 2.5, 8.0)
    assert '| rigid | wheels | 0.5 Hz | 4.5 |' in markdown([entry]) and '60.7 %' in \
        markdown([entry])
    assert '| rigid | wheels | 0.5 Hz, exact | 4.5 |' in markdown([exact])
    with pytest.raises(ValueError, match='terrain must be true or false'):
        TrialSettings(terrain='yes')
