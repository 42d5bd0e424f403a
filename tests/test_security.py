"""Who may command: mutual TLS and Zenoh access control on loopback with real sessions.

The daemon (a `rtcore run` process) uses configs/zenoh/daemon.json5; the operator and viewer
sessions here use operator.json5 / viewer.json5, all with TEST-ONLY certificates made for the
test by configs/zenoh/make_test_certs.py (openssl)."""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drivers.zenoh import JointRefSubscriber, subscribe_json
from drivers.zenoh.config_file import ZenohConfigError, load_zenoh_config, zenoh_config_dict
from rtcore.recording import load_record
from runtime_helpers import free_port, write_config

ROOT = Path(__file__).resolve().parent.parent
ZENOH_DIR = ROOT / "configs" / "zenoh"
ACL_TRACE = "zenoh::net::routing::interceptor::access_control=trace"


def make_certs(out: Path) -> None:
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command-line tool is needed to make the test certificates")
    spec = importlib.util.spec_from_file_location("make_test_certs", ZENOH_DIR / "make_test_certs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.make_test_certs(out)


@pytest.fixture
def zenoh_dir(tmp_path):
    d = tmp_path / "zenoh"
    d.mkdir()
    for f in ("daemon.json5", "operator.json5", "viewer.json5"):
        shutil.copy(ZENOH_DIR / f, d / f)
    make_certs(d / "certs")
    return d


def wait_for(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


def test_only_the_operator_commands_viewers_read_and_a_denied_put_is_traced(tmp_path, zenoh_dir):
    import zenoh

    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    cfg = write_config(tmp_path, f"""
period: 0.001
pipeline:
  - type: joint_filter
    params: {{loop: true, waypoints: [{{q: [0.5, -0.5], dwell: 0.2}}, {{q: [-0.5, 0.5], dwell: 0.2}}]}}
driver: {{type: zenoh, config_file: zenoh/daemon.json5, listen: ["{endpoint}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}
""", robot="secure")
    log = tmp_path / "daemon.log"  # rtcore's stderr
    trace_log = tmp_path / "zenoh.log"  # Zenoh's log goes to stdout
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}", RUST_LOG=f"warn,{ACL_TRACE}")
    with open(log, "w") as err, open(trace_log, "w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "rtcore.cli", "run", str(cfg), "--realtime", "--duration", "600",
                                 "--record", str(tmp_path / "runs")], stdout=out, stderr=err,
                                text=True, env=env, cwd=tmp_path)
    connect = {"connect/endpoints": [endpoint]}
    sessions = []
    try:
        # connect once the daemon listens (a peer does not retry a refused connect at open)
        assert wait_for(lambda: "loop running" in log.read_text() or proc.poll() is not None, 600)  # cold numba
        assert proc.poll() is None, log.read_text()[-3000:]
        viewer = zenoh.open(load_zenoh_config(zenoh_dir / "viewer.json5", overrides=connect))
        operator = zenoh.open(load_zenoh_config(zenoh_dir / "operator.json5", overrides=connect))
        sessions += [viewer, operator]
        viewer_zid = str(viewer.info.zid())
        refs = JointRefSubscriber(viewer, "secure")
        events: list[dict] = []
        subscribe_json(viewer, "secure", "events", events.append)
        assert wait_for(lambda: refs.received > 100, 60), log.read_text()[-3000:]  # a viewer reads

        # a session with the CA but no client certificate: mutual TLS refuses it
        anon_doc = zenoh_config_dict(zenoh_dir / "viewer.json5", overrides=connect)
        for k in ("connect_certificate", "connect_private_key"):
            del anon_doc["transport"]["link"]["tls"][k]
        anon = zenoh.open(zenoh.Config.from_json5(json.dumps(anon_doc)))
        sessions.append(anon)
        anon_refs = JointRefSubscriber(anon, "secure")

        viewer.put("rtcore/secure/cmd", json.dumps({"type": "speed", "factor": 0.5, "id": "from-viewer"}))
        anon.put("rtcore/secure/cmd", json.dumps({"type": "speed", "factor": 0.5, "id": "from-anon"}))
        operator.put("rtcore/secure/cmd", json.dumps({"type": "speed", "factor": 0.25, "id": "from-operator"}))
        assert wait_for(lambda: any(e.get("id") == "from-operator" for e in events), 20), events
        time.sleep(1.0)  # the other two would have been applied at the same cycle boundary
        assert anon_refs.received == 0
    finally:
        for s in sessions:
            s.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    assert proc.returncode == 0, log.read_text()[-3000:]
    rec = load_record(next((tmp_path / "runs").glob("*/record.npz")))
    ids = {e.get("id"): e["type"] for e in rec["events"] if e["type"].startswith("command_")}
    assert ids == {"from-operator": "command_accepted"}
    # the daemon side: Zenoh's access-control trace names the identity and the denied message
    trace = trace_log.read_text()
    denied = [ln for ln in trace.splitlines() if "unauthorized to Put (ingress) on rtcore/secure/cmd" in ln]
    # (the first check names the certificate, later ones the cached verdict by Zenoh id)
    assert any("CertCommonName(viewer)" in ln for ln in denied), denied[:3]
    assert all("CertCommonName(viewer)" in ln or viewer_zid in ln for ln in denied), denied[:3]
    assert any("CertCommonName(operator)" in ln and "is authorized to Put (ingress) on rtcore/secure/cmd" in ln
               for ln in trace.splitlines())


def test_user_zenoh_file_keeps_its_keys_and_gets_rtcore_defaults_elsewhere(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('{ mode: "client", // a comment\n connect: { endpoints: ["tcp/127.0.0.1:1"] }, }')
    doc = zenoh_config_dict(f)
    assert doc["mode"] == "client"  # the file's choice stands
    assert doc["scouting"]["multicast"]["enabled"] is False  # rtcore's default fills the gap
    f.write_text('{ scouting: { multicast: { enabled: true } } }')
    assert zenoh_config_dict(f)["scouting"]["multicast"]["enabled"] is True
    f.write_text('{ transport: { link: { tls: { root_ca_certificate: "certs/none.pem" } } } }')
    with pytest.raises(ZenohConfigError) as ei:
        zenoh_config_dict(f)
    assert ei.value.key == "transport/link/tls/root_ca_certificate" and str(tmp_path / "certs") in ei.value.reason
    f.write_text("{ mode: ")
    with pytest.raises(ZenohConfigError, match="not valid JSON5"):
        zenoh_config_dict(f)


# --- the documented operator workflow: rtcore list / echo / send per identity --------------------

def _client_file(d: Path, name: str, cert: Path | None, key: Path | None, ca: Path) -> Path:
    """A client's Zenoh file like operator.json5, with its own certificate (None: none at all)."""
    tls = {"root_ca_certificate": str(ca), "enable_mtls": True, "verify_name_on_connect": True}
    if cert is not None:
        tls.update(connect_certificate=str(cert), connect_private_key=str(key))
    doc = {"mode": "peer", "listen": {"endpoints": []}, "connect": {"endpoints": ["tls/127.0.0.1:7448"]},
           "scouting": {"multicast": {"enabled": False}}, "transport": {"link": {"tls": tls}}}
    path = d / f"{name}.json5"
    path.write_text(json.dumps(doc))
    return path


def _rtcore(*args: str, env: dict, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtcore.cli", *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


def test_operator_workflow_per_identity_with_the_shipped_acl(tmp_path, zenoh_dir):
    """The secure daemon (configs/zenoh/daemon.json5) and five peers, each through the CLI:
    operator lists, echoes and commands; viewer lists and echoes, its command is denied; a peer
    without a certificate, one whose certificate is from a foreign CA and one with a common name
    no rule names get nothing at all."""
    from concurrent.futures import ThreadPoolExecutor

    spec = importlib.util.spec_from_file_location("make_test_certs", ZENOH_DIR / "make_test_certs.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    certs = zenoh_dir / "certs"
    mk.make_test_certs(certs, identities=mk.IDENTITIES + ("intruder",))  # a CN no rule names
    foreign = mk.make_test_certs(tmp_path / "foreign", identities=("operator",))  # same CN, other CA
    ca = certs / "ca.pem"
    files = {
        "operator": zenoh_dir / "operator.json5",
        "viewer": zenoh_dir / "viewer.json5",
        "anonymous": _client_file(tmp_path, "anonymous", None, None, ca),
        "foreign_ca": _client_file(tmp_path, "foreign_ca", foreign / "operator.pem", foreign / "operator.key", ca),
        "wrong_cn": _client_file(tmp_path, "wrong_cn", certs / "intruder.pem", certs / "intruder.key", ca),
    }
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    cfg = write_config(tmp_path, f"""
period: 0.001
pipeline:
  - type: "planners.filters.block:JointFilterBlock"
    params: {{loop: true, waypoints: [{{q: [0.5, -0.5], dwell: 0.2}}, {{q: [-0.5, 0.5], dwell: 0.2}}]}}
driver: {{type: zenoh, config_file: zenoh/daemon.json5, listen: ["{endpoint}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}
""", robot="secure")
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    log = tmp_path / "daemon.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "rtcore.cli", "run", str(cfg), "--realtime", "--duration",
                                 "600", "--record", str(tmp_path / "runs")], stdout=subprocess.DEVNULL, stderr=err,
                                text=True, env=env, cwd=tmp_path)
    try:
        assert wait_for(lambda: "loop running" in log.read_text() or proc.poll() is not None, 600)  # cold numba
        assert proc.poll() is None, log.read_text()[-3000:]

        def client(who: str, verb: str) -> tuple[str, str, subprocess.CompletedProcess]:
            net = ["--zenoh-config", str(files[who]), "--connect", endpoint]
            if verb == "list":
                args = ["list", *net, "--timeout", "2"]
            elif verb == "echo":
                args = ["echo", "secure", *net, "--count", "20", "--every", "1", "--duration", "10", "--wait", "3"]
            else:
                args = ["send", "secure", json.dumps({"type": "speed", "factor": 0.5, "id": f"from-{who}"}), *net,
                        "--timeout", "3"]
            return who, verb, _rtcore(*args, env=env)

        jobs = [(who, verb) for who in files for verb in ("list", "echo", "send")]
        with ThreadPoolExecutor(max_workers=5) as pool:
            results = {(w, v): r for w, v, r in pool.map(lambda j: client(*j), jobs)}
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)

    def show(who, verb):
        r = results[(who, verb)]
        return f"{who} {verb}: rc {r.returncode}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"

    # operator: command + read
    assert results[("operator", "list")].returncode == 0 and "secure" in results[("operator", "list")].stdout, \
        show("operator", "list")
    assert results[("operator", "echo")].returncode == 0 and "ref seq" in results[("operator", "echo")].stdout, \
        show("operator", "echo")
    assert results[("operator", "send")].returncode == 0 and "accepted" in results[("operator", "send")].stdout, \
        show("operator", "send")
    # viewer: read only
    assert results[("viewer", "list")].returncode == 0 and "secure" in results[("viewer", "list")].stdout, \
        show("viewer", "list")
    assert results[("viewer", "echo")].returncode == 0 and "ref seq" in results[("viewer", "echo")].stdout, \
        show("viewer", "echo")
    assert results[("viewer", "send")].returncode == 3, show("viewer", "send")
    assert "accepted" not in results[("viewer", "send")].stdout
    # no certificate, a foreign CA's certificate, a common name no rule names: nothing
    for who in ("anonymous", "foreign_ca", "wrong_cn"):
        for verb in ("list", "echo", "send"):
            r = results[(who, verb)]
            assert r.returncode == 3, show(who, verb)
            assert "ref seq" not in r.stdout and "accepted" not in r.stdout, show(who, verb)
    assert proc.returncode == 0, log.read_text()[-3000:]
    rec = load_record(next((tmp_path / "runs").glob("*/record.npz")))
    ids = {e.get("id"): e["type"] for e in rec["events"] if e["type"].startswith("command_")}
    assert ids == {"from-operator": "command_accepted"}


def test_a_plain_tcp_endpoint_on_a_tls_config_is_refused(tmp_path, zenoh_dir):
    """--listen tcp/... (or a YAML listen) must not silently replace the file's TLS by plain TCP."""
    cfg = write_config(tmp_path, """
period: 0.001
pipeline:
  - type: "planners.filters.block:JointFilterBlock"
    params: {waypoints: [{q: [0.5, -0.5]}]}
driver: {type: zenoh, config_file: zenoh/daemon.json5}
""", robot="secure")
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    r = _rtcore("run", str(cfg), "--duration", "0.01", "--no-record", "--listen", f"tcp/127.0.0.1:{free_port()}",
                env=env)
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    assert "not a TLS endpoint" in r.stderr, r.stderr[-2000:]
    # a client the same: its --connect tcp/... on operator.json5 is refused before connecting
    r = _rtcore("send", "secure", '{"type": "stop"}', "--zenoh-config", str(zenoh_dir / "operator.json5"),
                "--connect", "tcp/127.0.0.1:9", "--timeout", "0.5", env=env)
    assert r.returncode == 2 and "not a TLS endpoint" in r.stderr, (r.returncode, r.stderr[-2000:])
