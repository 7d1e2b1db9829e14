"""A throw-away certificate authority for TLS tests (openssl, keys in the test's tmp dir)."""
from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

SAN = "subjectAltName=DNS:localhost,IP:127.0.0.1\n"  # every test endpoint is on this machine


@dataclass(frozen=True)
class Pki:
    dir: Path
    ca: Path

    def cert(self, name: str) -> Path:
        return self.dir / f"{name}.pem"

    def key(self, name: str) -> Path:
        return self.dir / f"{name}.key"


def _run(*args: str) -> None:
    subprocess.run(args, check=True, capture_output=True)


def make_pki(d: Path, names: list[str], ca_name: str = "swarmlink-test-ca") -> Pki:
    """A CA, and for each name a key and a certificate with CN=name valid for localhost/127.0.0.1."""
    d.mkdir(parents=True, exist_ok=True)
    ca_key, ca = d / "ca.key", d / "ca.pem"
    _run("openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca),
         "-days", "1", "-subj", f"/CN={ca_name}")
    ext = d / "san.ext"
    ext.write_text(SAN)
    pki = Pki(d, ca)
    for name in names:
        csr = d / f"{name}.csr"
        _run("openssl", "req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(pki.key(name)), "-out", str(csr),
             "-subj", f"/CN={name}")
        _run("openssl", "x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
             "-out", str(pki.cert(name)), "-days", "1", "-extfile", str(ext))
    return pki
