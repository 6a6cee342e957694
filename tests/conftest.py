"""Fixtures of the graph-level tests: two "hosts" (Linux network namespaces joined by a veth
pair), used by the multi-host run (test_multihost.py) and the Dask campaign across hosts
(test_campaign.py)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator

import pytest


def _ip(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=False)


@pytest.fixture
def two_hosts() -> Iterator[dict[str, str]]:
    """Two network namespaces joined by a veth pair; removed afterwards."""
    if shutil.which('ip') is None:
        pytest.skip('multi-host test needs iproute2 (`ip`), not installed')
    if os.geteuid() != 0:
        pytest.skip('multi-host test needs root to create network namespaces (ip netns add)')
    n = os.getpid() % 250 + 1
    hosts = {
        'sim': f'wc{os.getpid()}s',
        'chain': f'wc{os.getpid()}c',
        'sim_ip': f'10.77.{n}.1',
        'chain_ip': f'10.77.{n}.2',
        'sim_dev': f'wv{os.getpid()}s',
        'chain_dev': f'wv{os.getpid()}c',
    }
    made: list[str] = []
    try:
        for role in ('sim', 'chain'):
            r = _ip('netns', 'add', hosts[role])
            if r.returncode != 0:
                pytest.skip(f'cannot create a network namespace here: {r.stderr.strip()}')
            made.append(hosts[role])
        steps = [
            ('link', 'add', hosts['sim_dev'], 'type', 'veth', 'peer', 'name', hosts['chain_dev']),
            ('link', 'set', hosts['sim_dev'], 'netns', hosts['sim']),
            ('link', 'set', hosts['chain_dev'], 'netns', hosts['chain']),
            ('-n', hosts['sim'], 'addr', 'add', hosts['sim_ip'] + '/24', 'dev', hosts['sim_dev']),
            (
                '-n',
                hosts['chain'],
                'addr',
                'add',
                hosts['chain_ip'] + '/24',
                'dev',
                hosts['chain_dev'],
            ),
            ('-n', hosts['sim'], 'link', 'set', hosts['sim_dev'], 'up'),
            ('-n', hosts['chain'], 'link', 'set', hosts['chain_dev'], 'up'),
            ('-n', hosts['sim'], 'link', 'set', 'lo', 'up'),
            ('-n', hosts['chain'], 'link', 'set', 'lo', 'up'),
        ]
        for step in steps:
            r = _ip(*step)
            if r.returncode != 0:
                pytest.skip(f'cannot build the veth link (ip {" ".join(step)}): {r.stderr.strip()}')
        yield hosts
    finally:
        for ns in made:
            _ip('netns', 'del', ns)  # deleting a namespace deletes its end of the veth
