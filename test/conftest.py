"""Test-wide set-up: keep DDS on loopback, on a domain of this run's own.

Set here, at import, so that it holds before anything imports rclpy, however pytest is
started (./run.sh test, .ci/run, or plain `python -m pytest`).
"""
import os
import sys
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A domain of our own (1..100) unless the caller chose one, so parallel runs don't mix.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
if os.environ.get('VIRTUAL_ENV') and not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = os.environ['VIRTUAL_ENV']

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
