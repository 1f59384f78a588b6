"""Tier 1: command-line options that set a node parameter refuse what the node would."""
import argparse
import math

from asoc_ros import ablation, experiments
from asoc_ros.node_parameters import PathFollowerParameters, SimParameters
from asoc_ros.nodes.bringup_options import parse_args
from asoc_ros.params import check_range, option_type, parameters
import pytest

pytestmark = pytest.mark.unit


def spec(cls, name):
    return next(p.spec for p in parameters(cls) if p.name == name)


def test_the_range_is_the_parameters_own_scaled():
    sigma = spec(SimParameters, 'terrain.sigma')
    to_cm = option_type(SimParameters, 'terrain.sigma', 100.0)
    assert to_cm(str(sigma.high * 100.0)) == sigma.high * 100.0
    assert to_cm('0') == 0.0
    for bad in (str(sigma.high * 100.0 + 0.1), '-0.1', 'nan', 'inf'):
        with pytest.raises(argparse.ArgumentTypeError, match=r'must be in \[0, 50\]'):
            to_cm(bad)
    with pytest.raises(argparse.ArgumentTypeError, match="not a number: 'three'"):
        to_cm('three')
    assert check_range(SimParameters, 'fix_position_noise', 0.01) == 0.01
    with pytest.raises(ValueError, match=r'^fix_noise must be in \[0, 10\] \(the parameter '
                       r'fix_position_noise\), got -1.0$'):
        check_range(SimParameters, 'fix_position_noise', -1.0, label='fix_noise')
    with pytest.raises(StopIteration):  # a name no field has is a programming error
        check_range(SimParameters, 'no_such_parameter', 1.0)


@pytest.mark.parametrize('option, parameter, cls, scale', [
    ('--sigma-cm', 'terrain.sigma', SimParameters, 100.0),
    ('--rtf', 'real_time_factor', SimParameters, 1.0),
    ('--fix-noise', 'fix_position_noise', SimParameters, 1.0),
    ('--accelerometer', 'accel_bias_noise', SimParameters, 1.0),
    ('--planner', 'planner.acceleration', PathFollowerParameters, 1.0),
])
def test_bringup_refuses_what_its_nodes_would(option, parameter, cls, scale, capsys):
    high = spec(cls, parameter).high * scale
    args, _ = parse_args([option, repr(high)])
    assert getattr(args, option[2:].replace('-', '_')) == high
    for bad in (high * 1.01, -1.0, math.nan):
        with pytest.raises(SystemExit) as exit_:
            parse_args([option, repr(bad)])
        assert exit_.value.code == 2
        assert f'argument {option}: the value must be in' in capsys.readouterr().err


@pytest.mark.parametrize('main, argv', [
    (experiments.main, ['--planner', '21']), (experiments.main, ['--fix-noise', '-1']),
    (experiments.main, ['--accelerometer', 'nan']), (ablation.main, ['--planner', '-1']),
])
def test_the_study_commands_refuse_out_of_range_settings(main, argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert f'argument {argv[0]}: the value must be in' in capsys.readouterr().err
