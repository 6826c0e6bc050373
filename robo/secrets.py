"""Secrets stay out of configs, logs and files.

A secret (the policy server's token) is never a config value: it would reach params.yaml (committed),
MLflow's params (possibly a shared server), the shell history and `ps`. It comes from an environment
variable or a file only its owner can read (`read_secret`). And whatever robo logs or writes of a
config — MLflow params, a checkpoint's config.json, a sweep's job records — goes through `redact`,
which blanks every value whose key is named like a secret.
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from robo.errors import ConfigError, RoboError

# a key (its last dotted part) with one of these words in it, between underscores or at an end
SECRET_WORDS = ("token", "secret", "password", "passwd", "key", "apikey", "credential", "credentials")
_SECRET = re.compile(r"(?:^|_)(?:" + "|".join(SECRET_WORDS) + r")(?:$|_)", re.IGNORECASE)
REDACTED = "<redacted>"


# a key that names where a secret is (`token_env`, `tls_key_file`) holds no secret itself
REFERENCE = re.compile(r"_(?:env|file|path|dir)$", re.IGNORECASE)


def is_secret(key: str) -> bool:
    """Whether a (dotted) key is named like a secret: `deploy.token`, `db_password`, `api_key`, but not
    `deploy.token_env` (the variable's name) or `deploy.tls_key_file` (a path)."""
    last = str(key).rsplit(".", 1)[-1]
    return bool(_SECRET.search(last)) and not REFERENCE.search(last)


def redact(data: Any) -> Any:
    """`data` with the value of every key named like a secret replaced, at any depth (a copy)."""
    if isinstance(data, Mapping):
        return {k: (REDACTED if is_secret(k) and v is not None else redact(v)) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return type(data)(redact(v) for v in data)
    return data


def redact_overrides(overrides: list[str]) -> list[str]:
    """Hydra overrides with the value of a secret-named key replaced (`a.token=x` -> `a.token=<redacted>`)."""
    out = []
    for o in overrides:
        key, sep, _ = o.partition("=")
        out.append(f"{key}={REDACTED}" if sep and is_secret(key.lstrip("+~")) else o)
    return out


def refuse_as_config(key: str) -> ConfigError:
    """The error for a secret given as a config value."""
    return ConfigError(f"{key}: a secret is never a config value (it would reach params.yaml, MLflow, the shell "
                       "history and ps): put it in an environment variable or a file only you can read, and name "
                       "that (e.g. deploy.token_env=ROBO_DEPLOY_TOKEN or deploy.token_file=~/.robo/token)")


def read_secret(env: str | None, file: str | None, what: str) -> str | None:
    """The secret from the file `file` (its mode must give no access to group or others, as ssh asks of
    its keys) or else from the environment variable `env`; None when neither holds one."""
    if file:
        path = Path(file).expanduser()
        try:
            mode = path.stat().st_mode
        except OSError as exc:
            raise RoboError(f"{what}: cannot read {path} ({exc.strerror})") from None
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise RoboError(f"{what}: {path} is readable by others (mode {stat.S_IMODE(mode):o}); "
                            f"chmod 600 {path}")
        value = path.read_text().strip()
        if not value:
            raise RoboError(f"{what}: {path} is empty")
        return value
    if env:
        value = os.environ.get(env, "").strip()
        return value or None
    return None
