"""Session configs: a config file supplies what it sets, and the run's own endpoints fill what it leaves alone."""

from __future__ import annotations

import json
from pathlib import Path

from protocol.transport import client_config, router_config


def test_a_config_file_that_sets_no_endpoints_gets_the_runs_not_zenohs_fixed_default_port(tmp_path: Path) -> None:
    tls_only = tmp_path / "tls.json5"
    tls_only.write_text(json.dumps({"transport": {"link": {"tls": {"enable_mtls": True}}}}))
    router = router_config(["tls/127.0.0.1:4100"], str(tls_only))
    assert json.loads(router.get_json("listen/endpoints")) == ["tls/127.0.0.1:4100"]
    client = client_config(["tls/127.0.0.1:4100"], str(tls_only))
    assert json.loads(client.get_json("connect/endpoints")) == ["tls/127.0.0.1:4100"]
    assert json.loads(client.get_json("mode")) == "client"


def test_a_config_file_that_sets_its_endpoints_keeps_them(tmp_path: Path) -> None:
    own = tmp_path / "own.json5"
    own.write_text(json.dumps({"mode": "client", "connect": {"endpoints": ["tcp/10.0.0.1:7000"]}}))
    assert json.loads(client_config(["tcp/127.0.0.1:1"], str(own)).get_json("connect/endpoints")) == [
        "tcp/10.0.0.1:7000"
    ]
