"""Check a LeRobot v3.0 dataset against its own metadata, read-only. Every problem names the
episode, file and column; the report is a JSON-able dict (a DVC metric)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from robo import atomic
from robo.dataset import layout
from robo.dataset import meta as mt
from robo.dataset import statistics as st
from robo.dataset.config import ValidateConfig
from robo.env.config import TaskConfig
from robo.errors import RoboError

CHECKS = ("info", "tasks", "episodes", "data", "timestamps", "finite", "task_index", "videos",
          "stats", "calibration", "commit", "quarantine")


class Report:
    def __init__(self, root: Path):
        self.root = root
        self.checks = {c: {"status": "ok", "errors": 0, "warnings": 0} for c in CHECKS}
        self.errors: list[dict] = []
        self.warnings: list[dict] = []
        # After a save was interrupted (journal present), what the writer's repair on resume
        # fixes (uncommitted rows, lagging totals/stats) is a warning: the committed episodes
        # are judged on their own.
        self.interrupted = False

    def problem(self, check: str, msg: str) -> None:
        """An error, or a warning when it is the trace of an interrupted save."""
        if self.interrupted:
            self.warn(check, msg + " [interrupted save; repaired on resume]")
        else:
            self.error(check, msg)

    def error(self, check: str, msg: str) -> None:
        self.checks[check]["status"] = "error"
        self.checks[check]["errors"] += 1
        self.errors.append({"check": check, "message": msg})

    def warn(self, check: str, msg: str) -> None:
        if self.checks[check]["status"] == "ok":
            self.checks[check]["status"] = "warning"
        self.checks[check]["warnings"] += 1
        self.warnings.append({"check": check, "message": msg})

    def skip(self, check: str, why: str) -> None:
        self.checks[check].update(status="skipped", detail=why)

    def to_dict(self, **extra) -> dict:
        return {"dataset": str(self.root), "ok": not self.errors, "num_errors": len(self.errors),
                "num_warnings": len(self.warnings), **extra, "checks": self.checks,
                "errors": self.errors, "warnings": self.warnings}


def validate_dataset(root, check_videos: bool = True, calibration: dict | None = None,
                     tolerance_s: float = 1e-4, stats_rtol: float = 1e-4) -> dict:
    """Run every check; never raises for dataset problems (they are in the report), never writes.

    `calibration`: {motor: (low, high)} joint limits in dataset units (see `calibration_limits`).
    """
    root = Path(root)
    rep = Report(root)
    try:
        info = layout.read_json(root / layout.INFO)
        layout.check_version(info, root)
    except RoboError as e:
        rep.error("info", str(e))
        return rep.to_dict(episodes=0, frames=0)
    fps = info.get("fps")
    features = info.get("features") or {}
    if not isinstance(fps, int) or fps <= 0:
        rep.error("info", f"meta/info.json: fps {fps!r} must be a positive integer")
        return rep.to_dict(episodes=0, frames=0)
    for key, ft in features.items():
        if "dtype" not in ft or not isinstance(ft.get("shape"), list):
            rep.error("info", f"meta/info.json: feature {key!r} needs dtype and a shape list")
    for key in layout.DEFAULT_FEATURES:
        if key not in features:
            rep.error("info", f"meta/info.json: feature {key!r} is missing")
    if rep.errors:
        return rep.to_dict(episodes=0, frames=0)
    if (root / layout.JOURNAL).exists():
        rep.interrupted = True
        rep.warn("commit", f"{layout.JOURNAL}: a save was interrupted; the committed episodes are checked. "
                 "DatasetWriter.open (record.resume=true) drops the partial episode's bytes")
    if (root / layout.STAGING).exists():
        rep.warn("commit", f"{layout.STAGING}/: frames of an unsaved episode (ignored; set aside on resume)")
    aside = sorted((root / layout.QUARANTINE).glob("*/repair.json")) if (root / layout.QUARANTINE).is_dir() else []
    if aside:
        files = sum(1 for p in (root / layout.QUARANTINE).rglob("*") if p.is_file() and p.name != "repair.json")
        rep.warn("quarantine", f"{layout.QUARANTINE}/: {files} file(s) set aside by {len(aside)} repair(s) of "
                 f"interrupted saves ({', '.join(p.parent.name for p in aside)}; see repair.json); readers ignore "
                 "them; delete them with validate.clear_quarantine=true")

    try:
        tasks = mt.read_tasks(root)
    except RoboError as e:
        rep.error("tasks", str(e))
        tasks = []
    try:
        episodes = mt.read_episodes(root)
    except RoboError as e:
        rep.error("episodes", str(e))
        return rep.to_dict(episodes=0, frames=0)
    _check_episode_table(rep, info, episodes, tasks)
    data_stats = _check_data(rep, root, info, episodes, tasks, tolerance_s, calibration)
    vkeys = layout.video_keys(features)
    if vkeys:
        _check_videos(rep, root, info, episodes, check_videos, tolerance_s)
    else:
        rep.skip("videos", "no video features")
    if calibration is None:
        rep.skip("calibration", "no calibration given")
    elif not calibration:
        rep.skip("calibration", "the calibration lists no motors (robot=direct: the task's own actuators)")
    _check_stats(rep, root, features, episodes, data_stats, stats_rtol)
    return rep.to_dict(episodes=len(episodes), frames=int(sum(e["length"] for e in episodes)))


def _check_episode_table(rep: Report, info: dict, episodes: list[dict], tasks: list[str]) -> None:
    n = len(episodes)
    frames = int(sum(int(e["length"]) for e in episodes))
    for key, have in (("total_episodes", n), ("total_frames", frames), ("total_tasks", len(tasks))):
        if info.get(key) != have:
            rep.problem("info", f"meta/info.json: {key} is {info.get(key)} but the dataset has {have}")
    expect_to = 0
    for i, e in enumerate(episodes):
        ep = e["episode_index"]
        if ep != i:
            rep.error("episodes", f"meta/episodes: episode_index {ep} at position {i} (must be 0..{n - 1})")
        lo, hi, length = e["dataset_from_index"], e["dataset_to_index"], e["length"]
        if length <= 0 or hi - lo != length:
            rep.error("episodes", f"episode {ep}: length {length} but dataset_from/to_index {lo}..{hi}")
        if lo != expect_to:
            rep.error("episodes", f"episode {ep}: dataset_from_index {lo}, expected {expect_to} "
                      "(episode bounds must be contiguous)")
        expect_to = hi
        for t in e.get("tasks") or []:
            if t not in tasks:
                rep.error("task_index", f"episode {ep}: task {t!r} is not in meta/tasks.parquet")


def _expected_types(features: dict) -> dict[str, pa.DataType]:
    return {k: layout.arrow_type(features[k]) for k in layout.data_keys(features)}


def _check_data(rep, root, info, episodes, tasks, tol, calibration) -> dict:
    """Per file and episode: schema, row bounds, index, timestamps, NaN/Inf, task_index, limits.
    Returns exact per-feature min/max over all rows (for the stats check)."""
    features = info["features"]
    fps = info["fps"]
    expected = _expected_types(features)
    by_file: dict[str, list[dict]] = {}
    for e in episodes:
        by_file.setdefault(layout.data_path(e["data/chunk_index"], e["data/file_index"]), []).append(e)
    on_disk = {str(p.relative_to(root)) for p in (root / "data").glob("*/*.parquet")}
    for extra in sorted(on_disk - set(by_file)):
        rep.problem("data", f"{extra}: not referenced by any episode (LeRobot would load its rows)")
    numeric = [k for k in layout.numeric_keys(features)]
    mins: dict[str, np.ndarray] = {}
    maxs: dict[str, np.ndarray] = {}
    limits = _limit_columns(features, calibration) if calibration else {}
    if calibration and not limits:
        rep.warn("calibration", "no action/observation.state names match the calibrated motors")
    for rel, eps in by_file.items():
        path = root / rel
        if not path.exists():
            rep.error("data", f"{rel}: missing (episodes {[e['episode_index'] for e in eps]})")
            continue
        try:
            table = pq.read_table(path)
        except Exception as e:  # noqa: BLE001 - arrow raises many types for corrupt files
            rep.error("data", f"{rel}: unreadable parquet ({str(e).splitlines()[0]})")
            continue
        schema_ok = True
        for key, typ in expected.items():
            if key not in table.column_names:
                rep.error("data", f"{rel}: column {key!r} of info.json is missing")
                schema_ok = False
            elif not table.schema.field(key).type.equals(typ):
                got = table.schema.field(key).type
                try:
                    shape = list(layout.column_numpy(table.column(key)[:1]).shape[1:]) or [1]
                except ValueError:
                    shape = "?"
                if shape != list(features[key]["shape"]):
                    rep.error("data", f"{rel}: column {key!r} has shape {shape}, info.json says "
                              f"{features[key]['shape']}")
                    schema_ok = False
                else:
                    rep.error("data", f"{rel}: column {key!r} is {got}, info.json says dtype "
                              f"{features[key]['dtype']} ({typ})")
                    schema_ok = False
        for col in table.column_names:
            if col not in features:
                rep.warn("data", f"{rel}: column {col!r} is not a feature in info.json")
        if not schema_ok:
            continue
        cols = {k: layout.column_numpy(table.column(k), features[k]) for k in numeric}
        ep_col = cols["episode_index"]
        committed = np.zeros(len(ep_col), bool)
        for e in eps:
            ep = e["episode_index"]
            rows = np.nonzero(ep_col == ep)[0]
            committed[rows] = True
            if len(rows) != e["length"]:
                rep.error("data", f"episode {ep}: {len(rows)} rows in {rel}, meta/episodes says {e['length']}")
                continue
            index = cols["index"][rows]
            lo = e["dataset_from_index"]
            if not np.array_equal(index, np.arange(lo, lo + len(rows))):
                rep.error("data", f"episode {ep}: column 'index' in {rel} is not {lo}..{lo + len(rows) - 1}")
            if not np.array_equal(cols["frame_index"][rows], np.arange(len(rows))):
                rep.error("data", f"episode {ep}: column 'frame_index' in {rel} is not 0..{len(rows) - 1}")
            ts = cols["timestamp"][rows].astype(np.float64)
            if abs(ts[0]) > tol:
                rep.error("timestamps", f"episode {ep}: first timestamp {ts[0]:.6f} s, must be 0 ({rel})")
            steps = np.diff(ts)
            bad = np.nonzero(np.abs(steps - 1.0 / fps) > tol)[0]
            implied = 1.0 / np.median(steps) if len(steps) and np.median(steps) > 0 else fps
            if len(bad) and np.ptp(steps) <= 2 * tol and abs(implied - fps) > 0.01 * fps:
                rep.error("timestamps", f"episode {ep}: timestamps step {np.median(steps):.4f} s "
                          f"({implied:.2f} fps) but meta/info.json says fps {fps} ({rel})")
            elif len(bad):
                k = int(bad[0])
                rep.error("timestamps", f"episode {ep}: timestamp jumps {ts[k]:.4f} -> {ts[k + 1]:.4f} s at "
                          f"frame {k + 1} (step must be 1/fps = {1 / fps:.4f} s; {len(bad)} bad steps; {rel})")
            ti = cols["task_index"][rows]
            badt = np.nonzero((ti < 0) | (ti >= len(tasks)))[0]
            if len(badt):
                rep.error("task_index", f"episode {ep}: task_index {int(ti[badt[0]])} at frame {int(badt[0])} "
                          f"has no task in meta/tasks.parquet ({len(tasks)} tasks; {rel})")
            else:
                frame_tasks = sorted({tasks[int(t)] for t in np.unique(ti)})
                if sorted(e.get("tasks") or []) != frame_tasks:
                    rep.error("task_index", f"episode {ep}: meta/episodes tasks {e.get('tasks')} but its "
                              f"frames' task_index give {frame_tasks}")
            for key in numeric:
                v = cols[key][rows]
                if v.dtype.kind == "f":
                    finite = np.isfinite(v.reshape(len(v), -1))
                    if not finite.all():
                        r, c = np.argwhere(~finite)[0]
                        rep.error("finite", f"episode {ep}: column {key!r} has {int((~finite).sum())} NaN/Inf "
                                  f"values (first at frame {int(r)}, element {int(c)}; {rel})")
            for key, (idx, lo_hi) in limits.items():
                v = cols[key][rows][:, idx]
                out = (v < lo_hi[:, 0]) | (v > lo_hi[:, 1])
                if out.any():
                    r, c = np.argwhere(out)[0]
                    name = features[key]["names"][idx[c]]
                    rep.error("calibration", f"episode {ep}: {key}[{name}] = {v[r, c]:.4f} at frame {int(r)} is "
                              f"outside the calibrated range [{lo_hi[c, 0]:.4f}, {lo_hi[c, 1]:.4f}] ({rel})")
        if not committed.all():
            rep.problem("data", f"{rel}: {int((~committed).sum())} rows belong to no episode of meta/episodes")
        for key in numeric:
            v = cols[key][committed].astype(np.float64).reshape(int(committed.sum()), -1)
            if not len(v):
                continue
            with np.errstate(invalid="ignore"):
                lo_v, hi_v = np.nanmin(v, 0), np.nanmax(v, 0)
            mins[key] = lo_v if key not in mins else np.minimum(mins[key], lo_v)
            maxs[key] = hi_v if key not in maxs else np.maximum(maxs[key], hi_v)
    return {"min": mins, "max": maxs}


def _limit_columns(features: dict, calibration: dict) -> dict:
    """{feature: (column indices, (k, 2) limits)} for state/action names matching motors."""
    out = {}
    for key in ("observation.state", "action"):
        names = (features.get(key) or {}).get("names") or []
        idx, lims = [], []
        for j, name in enumerate(names):
            motor = name[:-4] if str(name).endswith(".pos") else name
            if motor in calibration:
                idx.append(j)
                lims.append(calibration[motor])
        if idx:
            out[key] = (np.asarray(idx), np.asarray(lims, np.float64))
    return out


def calibration_limits(doc: dict, specs: dict | None = None, margin: float = 0.0) -> dict:
    """Joint limits per motor from a calibration JSON ({"motors": {name: {id, drive_mode,
    homing_offset, range_min, range_max}}}, homed ticks). `specs` maps a motor to (mid,
    ticks_per_unit) from the robot description (robo.robot.motors); default (0, 4096/2π).
    value = mid + sign * (homed - 2047) / ticks_per_unit; `margin` widens by a range fraction."""
    motors = doc.get("motors")
    if not isinstance(motors, dict):
        raise RoboError("calibration file: no 'motors' object")
    out = {}
    for name, m in motors.items():
        try:
            lo_t, hi_t, mode = float(m["range_min"]), float(m["range_max"]), int(m.get("drive_mode", 0))
        except (KeyError, TypeError, ValueError):
            raise RoboError(f"calibration file: motors.{name} needs range_min, range_max, drive_mode") from None
        mid, tpu = (specs or {}).get(name, (0.0, 4096 / (2 * math.pi)))
        sign = -1.0 if mode else 1.0
        a, b = (mid + sign * (t - 2047) / tpu for t in (lo_t, hi_t))
        lo, hi = min(a, b), max(a, b)
        pad = (hi - lo) * margin
        out[name] = (lo - pad, hi + pad)
    return out


def load_calibration(path, specs: dict | None = None, margin: float = 0.0) -> dict:
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RoboError(f"validate.calibration {p}: unreadable ({e}); run `robo calibrate`, or pass "
                        "validate.calibration=null to skip the joint-limit check") from None
    return calibration_limits(doc, specs, margin)


def _check_videos(rep, root, info, episodes, decode: bool, tol: float) -> None:
    from robo.dataset import video as vid

    fps = info["fps"]
    features = info["features"]
    for key in layout.video_keys(features):
        h, w, _ = features[key]["shape"]
        vfps = (features[key].get("info") or {}).get("video.fps")
        if vfps is not None and vfps != fps:
            rep.error("info", f"meta/info.json: fps is {fps} but {key} has video.fps {vfps}")
        by_file: dict[str, list[dict]] = {}
        for e in episodes:
            rel = layout.video_path(key, e[f"videos/{key}/chunk_index"], e[f"videos/{key}/file_index"])
            by_file.setdefault(rel, []).append(e)
        on_disk = {str(p.relative_to(root)) for p in (root / "videos" / key).glob("*/*.mp4")}
        for extra in sorted(on_disk - set(by_file)):
            rep.warn("videos", f"{extra}: not referenced by any episode")
        for rel, eps in by_file.items():
            path = root / rel
            if not path.exists():
                rep.error("videos", f"{rel}: missing (episodes {[e['episode_index'] for e in eps]}, {key})")
                continue
            if not decode:
                continue
            try:
                pr = vid.probe(path)
            except RoboError as err:
                which = [e["episode_index"] for e in eps]
                rep.error("videos", f"{rel}: {str(err).split(': ', 1)[-1]} (episodes {which})")
                continue
            if (pr["height"], pr["width"]) != (h, w):
                rep.error("videos", f"{rel}: resolution {pr['width']}x{pr['height']}, info.json {key} says {w}x{h}")
            if pr["fps"] and len(pr["timestamps"]) > 1 and abs(pr["fps"] - fps) > 0.01 * fps:
                rep.error("videos", f"{rel}: the video runs at {pr['fps']:.3f} fps, meta/info.json says fps {fps}")
            times = pr["timestamps"]
            used = np.zeros(len(times), bool)
            for e in eps:
                ep = e["episode_index"]
                t0, t1 = e[f"videos/{key}/from_timestamp"], e[f"videos/{key}/to_timestamp"]
                if abs((t1 - t0) - e["length"] / fps) > tol + 0.5 / fps:
                    rep.error("videos", f"episode {ep}: {key} from/to_timestamp {t0:.4f}..{t1:.4f} s spans "
                              f"{(t1 - t0) * fps:.2f} frames, length is {e['length']}")
                sel = (times >= t0 - 0.5 / fps) & (times < t1 - 0.5 / fps)
                used |= sel
                n = int(sel.sum())
                if n != e["length"]:
                    rep.error("videos", f"episode {ep}: {key} has {n} decoded frames in {rel} "
                              f"[{t0:.3f}, {t1:.3f}) s but {e['length']} rows in the data")
                    continue
                want = t0 + np.arange(n) / fps
                off = np.abs(times[sel] - want)
                if off.max() > tol:
                    k = int(off.argmax())
                    rep.error("videos", f"episode {ep}: {key} frame {k} is at {times[sel][k]:.4f} s in {rel}, "
                              f"expected {want[k]:.4f} s")
            if not used.all():
                rep.warn("videos", f"{rel}: {int((~used).sum())} decoded frames belong to no episode")


def _check_stats(rep, root, features, episodes, data_stats, rtol) -> None:
    try:
        stats = mt.read_stats(root)
    except RoboError as e:
        rep.error("stats", str(e))
        return
    if not episodes:
        rep.skip("stats", "no episodes")
        return
    if not stats:
        rep.problem("stats", "meta/stats.json: missing or empty (run robo stats)")
        return
    wanted = [k for k in layout.numeric_keys(features)] + layout.video_keys(features)
    for key in wanted:
        s = stats.get(key)
        if s is None:
            rep.error("stats", f"meta/stats.json: no stats for feature {key!r}")
            continue
        missing = [n for n in st.STAT_NAMES if n not in s]
        if missing:
            rep.error("stats", f"meta/stats.json: {key} lacks {missing}")
            continue
        shape = tuple(features[key]["shape"])
        expect = (shape[2], 1, 1) if features[key]["dtype"] == "video" else shape
        if tuple(np.shape(s["mean"])) != expect:
            rep.error("stats", f"meta/stats.json: {key}.mean has shape {np.shape(s['mean'])}, expected {expect}")
            continue
        lo, hi, mean = (np.asarray(s[n], np.float64) for n in ("min", "max", "mean"))
        if np.any(lo > mean + 1e-9) or np.any(mean > hi + 1e-9):
            rep.error("stats", f"meta/stats.json: {key} mean is outside [min, max]")
        if key in data_stats["min"]:
            for name, ref in (("min", data_stats["min"][key]), ("max", data_stats["max"][key])):
                got = np.asarray(s[name], np.float64).reshape(-1)
                if got.shape == ref.shape and not np.allclose(got, ref, rtol=rtol, atol=1e-6, equal_nan=True):
                    j = int(np.argmax(np.abs(got - ref)))
                    rep.problem("stats", f"meta/stats.json: {key}.{name}[{j}] = {got[j]:.6g} but the data gives "
                              f"{ref[j]:.6g} (stale stats: run robo stats)")
    if episodes and not any(c.startswith("stats/") for c in episodes[0]):
        rep.warn("stats", "meta/episodes: no per-episode stats columns")


def validate(options: ValidateConfig, env: TaskConfig | None = None) -> dict:
    """`robo validate`: check the dataset `options.dataset`; joint limits against the calibration
    file (in the units of task `env`'s motors) when one is given."""
    limits = None
    if options.calibration:
        limits = load_calibration(options.calibration, _motor_specs(env), options.calibration_margin)
    report = validate_dataset(options.dataset, check_videos=options.check_videos, calibration=limits,
                              tolerance_s=options.tolerance_s, stats_rtol=options.stats_rtol)
    if options.clear_quarantine and (Path(options.dataset) / layout.QUARANTINE).exists():
        import shutil

        from robo.lock import writer_lock

        with writer_lock(options.dataset, "dataset"):  # a repair writing it now fails this one instead
            shutil.rmtree(Path(options.dataset) / layout.QUARANTINE)
        report["quarantine_cleared"] = True
    return report


def _motor_specs(env: TaskConfig | None) -> dict | None:
    """(mid, ticks_per_unit) per motor from the task's robot description, if the sim is there."""
    if env is None:
        return None
    try:
        from robo.env import make_env
        from robo.robot.sim.robot import motor_specs
    except ImportError:
        return None
    task = make_env(env)
    try:
        if not getattr(task, "servo_bus", True):
            return {}  # robot=direct: the task's own actuators, no motors (its calibration lists none)
        return {s.name: (s.mid, s.ticks_per_unit) for s in motor_specs(task)}
    finally:
        task.close()


def save_report(report: dict, path: str | Path) -> None:
    atomic.write_json(path, report)


def print_report(report: dict) -> None:
    from robo.console import console

    for table in render(report):
        console.print(table)


def raise_on_errors(report: dict) -> None:
    if report["errors"]:
        first = report["errors"][0]["message"]
        more = f" (+{report['num_errors'] - 1} more, see the report)" if report["num_errors"] > 1 else ""
        raise RoboError(f"validate: {report['dataset']}: {first}{more}")


def render(report: dict, max_messages: int = 15):
    """A rich table: one row per check (status, errors, warnings) and the first messages."""
    from rich.table import Table

    colour = {"ok": "green", "warning": "yellow", "error": "red", "skipped": "dim"}
    table = Table(title=f"validate {report['dataset']}: {report.get('episodes', 0)} episodes, "
                  f"{report.get('frames', 0)} frames")
    for col in ("check", "status", "errors", "warnings"):
        table.add_column(col)
    for name, c in report["checks"].items():
        s = c["status"]
        table.add_row(name, f"[{colour.get(s, 'white')}]{s}[/]", str(c["errors"]), str(c["warnings"]))
    if not report["errors"] and not report["warnings"]:
        return [table]
    msgs = Table(show_header=True, title=None)
    msgs.add_column("level")
    msgs.add_column("message", overflow="fold")
    for level, items in (("error", report["errors"]), ("warning", report["warnings"])):
        for m in items[:max_messages]:
            msgs.add_row(f"[{colour[level if level == 'error' else 'warning']}]{level}[/]",
                         f"{m['check']}: {m['message']}")
    return [table, msgs]
