"""Helpers of the deploy tests (a module of its own: every test folder has a `conftest`, so
`from conftest import ...` would reach whichever was loaded last)."""

from __future__ import annotations

import asyncio
import threading

import numpy as np
from robo_testing import tiny_policy

OBSTACLE = {"observation.state": {"dtype": "float32", "shape": [4], "names": None},
            "action": {"dtype": "float32", "shape": [2], "names": None}}
CAMERAS = {"observation.state": {"dtype": "float32", "shape": [6], "names": None},
           "action": {"dtype": "float32", "shape": [6], "names": None},
           **{f"observation.images.{c}": {"dtype": "video", "shape": [96, 96, 3], "names": None}
              for c in ("top", "wrist")}}


def stats_for(features: dict) -> dict:
    out = {}
    for key, ft in features.items():
        shape = (3, 1, 1) if key.startswith("observation.images.") else tuple(ft["shape"])
        out[key] = {"mean": np.zeros(shape), "std": np.ones(shape), "min": -np.ones(shape), "max": np.ones(shape)}
    return out


def certificates(folder):
    """A CA and a server certificate it signed for 127.0.0.1 and localhost (PEM files), and a second CA."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    folder.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)

    def cert(subject, key, issuer, issuer_key, ca, sans=()):
        b = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, subject)]))
             .issuer_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, issuer)])).public_key(key.public_key())
             .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
             .not_valid_after(now + datetime.timedelta(days=1))
             .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
        if sans:
            b = b.add_extension(x509.SubjectAlternativeName(list(sans)), critical=False)
        return b.sign(issuer_key, hashes.SHA256())

    def write(name, obj):  # a certificate, or a private key
        data = (obj.public_bytes(serialization.Encoding.PEM) if isinstance(obj, x509.Certificate) else
                obj.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                  serialization.NoEncryption()))
        (folder / name).write_bytes(data)
        return folder / name

    out = {}
    for ca_name in ("ca", "other_ca"):
        key = ec.generate_private_key(ec.SECP256R1())
        out[ca_name] = (key, cert(ca_name, key, ca_name, key, True))
        write(f"{ca_name}.pem", out[ca_name][1])
    server_key = ec.generate_private_key(ec.SECP256R1())
    sans = (x509.IPAddress(ipaddress.ip_address("127.0.0.1")), x509.DNSName("localhost"))
    server = cert("robo-test-server", server_key, "ca", out["ca"][0], False, sans)
    return {"ca": folder / "ca.pem", "other_ca": folder / "other_ca.pem", "cert": write("server.pem", server),
            "key": write("server-key.pem", server_key)}


def checkpoint(folder, name: str, features: dict, **values):
    from robo.train.checkpoint import save_checkpoint

    policy = tiny_policy(name, **values).build(features, stats_for(features))
    save_checkpoint(folder, policy, stats=stats_for(features), fps=30, step=1)
    return folder


class Running:
    """A PolicyServer on its own event loop thread (a port picked by the OS)."""

    def __init__(self, checkpoint, port: int = 0, host: str = "127.0.0.1", service: dict | None = None, **kw):
        from robo.deploy.server import InferenceService, PolicyServer

        self.server = PolicyServer(InferenceService(checkpoint, **(service or {})), host, port, **kw)
        self.loop = asyncio.new_event_loop()
        ready = threading.Event()

        def main():
            asyncio.set_event_loop(self.loop)
            self.stop = asyncio.Event()
            started = asyncio.Event()

            async def go():
                task = asyncio.ensure_future(self.server.serve(started, self.stop))
                await started.wait()
                ready.set()
                await task

            self.loop.run_until_complete(go())

        self.thread = threading.Thread(target=main, daemon=True)
        self.thread.start()
        assert ready.wait(60), "server did not start"
        self.port = self.server.port

    def close(self):
        self.loop.call_soon_threadsafe(self.stop.set)
        self.thread.join(10)
