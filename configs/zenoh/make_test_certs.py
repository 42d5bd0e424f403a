"""TEST-ONLY certificates for configs/zenoh/*.json5: a throw-away CA and one certificate per identity.

    python configs/zenoh/make_test_certs.py [OUT_DIR]   (default: configs/zenoh/certs, git-ignored)

EC P-256 keys, valid 2 days, subjectAltName IP:127.0.0.1 and DNS:localhost, CN = the identity
(daemon, operator, viewer, controller: the names daemon.json5's access control matches; router,
robot-<name>, operator-<name>: cell_router.json5's). Made
with the openssl command-line tool. The keys are unencrypted: never use them on a robot.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

IDENTITIES = ("daemon", "operator", "viewer", "controller",
              # a cell (cell_router.json5): the router, each robot's daemon, an operator per robot
              "router", "robot-comau_smartsix", "robot-quanser_2r", "operator-comau_smartsix",
              "operator-quanser_2r")
EXT = ("subjectAltName=IP:127.0.0.1,DNS:localhost\nbasicConstraints=CA:FALSE\n"
       "keyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n")


def _openssl(*args: str) -> None:
    subprocess.run(["openssl", *args], check=True, capture_output=True)


def make_test_certs(out: str | Path, identities=IDENTITIES, days: int = 2) -> Path:
    """Write ca.pem and <identity>.pem/.key for each identity into ``out``; return it."""
    if shutil.which("openssl") is None:
        raise RuntimeError("the openssl command-line tool is needed to make the test certificates")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes")
    _openssl("req", "-x509", *ec, "-keyout", str(out / "ca.key"), "-out", str(out / "ca.pem"), "-days", str(days),
             "-subj", "/CN=rtcore TEST-ONLY CA")
    with tempfile.TemporaryDirectory() as tmp:
        ext = Path(tmp) / "ext.cnf"
        ext.write_text(EXT)
        for who in identities:
            csr = Path(tmp) / f"{who}.csr"
            _openssl("req", *ec, "-keyout", str(out / f"{who}.key"), "-out", str(csr), "-subj", f"/CN={who}")
            _openssl("x509", "-req", "-in", str(csr), "-CA", str(out / "ca.pem"), "-CAkey", str(out / "ca.key"),
                     "-CAcreateserial", "-out", str(out / f"{who}.pem"), "-days", str(days), "-extfile", str(ext))
    (out / "ca.key").unlink()  # nothing more is signed with it
    (out / "ca.srl").unlink(missing_ok=True)
    return out


if __name__ == "__main__":
    target = sys.argv[1] if len(sys.argv) > 1 else Path(__file__).resolve().parent / "certs"
    print(make_test_certs(target))
