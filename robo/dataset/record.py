"""The recording loop: robot + teleoperation source → dataset writer, episode by episode.

Sim time drives the timestamps (frame k of an episode is at k / fps); `record.realtime`
additionally paces the loop to the wall clock. Failed takes of the scripted expert are
discarded and re-recorded (`record.discard_failed`). Ctrl-C keeps the saved episodes, drops the
one in progress and closes the dataset; a SIGKILL loses at most the episode in progress (the
writer commits each episode atomically).
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import numpy as np

from robo import tracking
from robo.dataset.config import RecordConfig
from robo.env.config import TaskConfig
from robo.errors import RoboError
from robo.robot.config import RobotConfig
from robo.teleop.config import TeleopConfig


def episode_seed(base: int, episode: int, attempt: int) -> int:
    """A distinct, reproducible seed per (dataset episode, take); resumes never repeat one."""
    return int(np.random.SeedSequence([int(base), int(episode), int(attempt)]).generate_state(1)[0])


def _json_safe(value):
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def open_writer(root: Path, env, rc):
    """Create the dataset, or reopen it to append (record.resume), or start its replacement
    (record.overwrite): that one is recorded beside it (`.<name>.record-<pid>`) and swapped in by
    `finish` once every episode is saved, so a crash or Ctrl-C keeps the old dataset whole."""
    from robo import atomic
    from robo.dataset import layout
    from robo.dataset.writer import DatasetWriter

    info = root / "meta" / "info.json"
    if rc.resume and rc.overwrite:
        raise RoboError("record.resume=true and record.overwrite=true contradict each other; pick one")
    if rc.resume:
        if not info.is_file():
            raise RoboError(f"record.resume=true: no dataset at {root} (no meta/info.json); record "
                            "without resume first")
        recorded = layout.read_json(info)  # checked before the repair in open(): a refused resume changes nothing
        if int(recorded.get("fps", -1)) != env.fps or _shapes(recorded.get("features", {})) != _shapes(env.features):
            raise RoboError(f"record.resume=true: {root} was recorded with other features or fps "
                            f"({recorded.get('fps')} fps); resume with the env it was recorded with")
        return DatasetWriter.open(root, max_file_mb=rc.max_file_mb)
    target = root
    if root.exists() and any(root.iterdir()):
        if not rc.overwrite:
            raise RoboError(f"{root}: a dataset is already there; pass record.resume=true to add "
                            "episodes or record.overwrite=true to replace it")
        if not info.is_file():
            raise RoboError(f"record.overwrite=true: {root} is not a dataset (no meta/info.json); "
                            "not replacing it")
        atomic.clean_siblings(root, "record")  # replacements a killed recording left
        target = atomic.sibling(root, "record")
        shutil.rmtree(target, ignore_errors=True)
    return DatasetWriter.create(target, fps=env.fps, features=env.features, robot_type=env.robot_type,
                                video_codec=str(rc.video_codec), max_file_mb=rc.max_file_mb)


def finish(writer, root: Path, complete: bool) -> None:
    """A replacement (record.overwrite) swaps in for the old dataset when it holds every episode; an
    incomplete one goes, and the old dataset stays."""
    from robo import atomic
    from robo.lock import lock_path

    if writer.root == root:
        return
    if complete:
        atomic.replace_dir(writer.root, root)
    else:
        shutil.rmtree(writer.root, ignore_errors=True)
    lock_path(writer.root).unlink(missing_ok=True)


def _shapes(features: dict) -> dict:
    return {k: (f["dtype"], list(f["shape"])) for k, f in features.items()
            if k.startswith(("observation.", "action"))}


def record_episode(robot, teleop, writer, task: str, seed: int, index: int, fps: int,
                   realtime: bool, tick=None, options: dict | None = None) -> tuple[dict, int]:
    """One take: reset (with the env's reset `options`), control loop until the task ends; frames
    go to the writer (not saved).

    `tick(n)` is called every 15 frames (progress display)."""
    info = robot.reset(seed=seed, options=options) if options else robot.reset(seed=seed)
    obs = robot.get_observation()
    teleop.reset(obs, info, np.random.default_rng([seed, 1]), index, writer.num_episodes)
    start, n = time.perf_counter(), 0
    while True:
        t = robot.env.sim_time
        action = teleop.act(obs)
        sent = robot.send_action(action)
        writer.add_frame({**obs, "action": sent}, task=task, timestamp=t)
        n += 1
        if robot.terminated or robot.truncated or teleop.done:
            break
        if tick is not None and n % 15 == 0:
            tick(n)
        obs = robot.get_observation()
        if realtime:
            lag = start + n / fps - time.perf_counter()
            if lag > 0:
                time.sleep(lag)
    return robot.last_info, n


def record(env: TaskConfig, robot: RobotConfig, teleop: TeleopConfig, options: RecordConfig, *,
           dataset: str | Path, calibration_dir: str | Path) -> dict:
    """Record `options.episodes` episodes (more, on resume) into `dataset`."""
    from robo.console import progress
    from robo.env import make_env
    from robo.robot import make_robot
    from robo.teleop import make_teleop

    rc = options
    task = make_env(env)
    per_scene = int(rc.instructions_per_scene)
    variants = getattr(task, "goal_variants", 0)
    if per_scene > 1 and per_scene > variants:
        can = f"has {variants} goals per scene; set it to 1..{variants}" if variants else \
            "cannot tell one scene another goal; set it to 1"
        raise RoboError(f"record.instructions_per_scene={per_scene}: env {env.name} {can}")
    arm = make_robot(robot, task, str(calibration_dir))
    arm.connect()
    arm.require_calibration()  # before touching the dataset folder
    root = Path(str(dataset))
    if teleop.name == "replay" and Path(str(teleop.dataset)).resolve() == root.resolve():
        raise RoboError(f"teleop.dataset={teleop.dataset} is the dataset being recorded "
                        "(paths.raw_dataset); record the replay into another folder, e.g. "
                        "paths.raw_dataset=data/replayed")
    source = make_teleop(teleop, task, int(rc.seed))
    from robo.lock import acquire, release

    held = acquire(root, "dataset")  # for the whole recording: an overwrite swaps its replacement in at the end
    try:
        writer = open_writer(root, task, rc)
    except BaseException:
        release(held)
        arm.disconnect()
        task.close()
        raise
    first = writer.num_episodes
    target = first + int(rc.episodes)
    instruction = str(env.task)
    discard = bool(rc.discard_failed) and not source.deterministic
    frames = discarded = failed_kept = 0
    interrupted = False
    wall0 = time.perf_counter()
    try:
        with progress() as bar:
            job = bar.add_task(f"record {env.name}", total=int(rc.episodes))

            def show(in_take: int = 0) -> None:
                q = writer.queue_state()
                rate = (frames + in_take) / max(time.perf_counter() - wall0, 1e-9)
                bar.update(job, info=f"{rate:.0f} frames/s · encoder queue {q['size']}/{q['maxsize']}"
                           f" (waited {q['blocked_s']:.1f} s) · discarded takes {discarded}")
            while writer.num_episodes < target:
                ep = writer.num_episodes
                for attempt in range(int(rc.max_attempts)):
                    scene, variant = ep, 0
                    if per_scene > 1 and attempt == 0:  # the group's first scene, told the next goal
                        scene, variant = first + (ep - first) // per_scene * per_scene, (ep - first) % per_scene
                    seed = source.episode_seed(scene - first, episode_seed(rc.seed, scene, attempt))
                    info, n = record_episode(arm, source, writer, instruction, seed, ep - first, task.fps,
                                             bool(rc.realtime), tick=show,
                                             options={"goal_variant": variant} if variant else None)
                    success = bool(info.get("is_success", False))
                    if success or not discard:
                        meta = {**info["episode_metadata"], **source.metadata, "success": success,
                                "attempt": attempt, "frames": n}
                        if "collision" in info:
                            meta["collision"] = bool(info["collision"])
                        writer.save_episode(_json_safe(meta))
                        frames += n
                        failed_kept += not success
                        break
                    writer.discard_episode()
                    discarded += 1
                else:
                    raise RoboError(
                        f"episode {ep}: {rc.max_attempts} takes of the {source.name} teleop failed in a "
                        "row; check the env config, or set record.discard_failed=false to keep them")
                elapsed = time.perf_counter() - wall0
                bar.advance(job)
                show()
                tracking.log_metrics({"episode_frames": n, "frames_per_s": frames / elapsed,
                                      "discarded_takes": discarded}, step=ep)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        # each step runs whatever the others do; an error here never hides the one that ended the loop
        failure = sys.exc_info()[1]
        complete = failure is None and not interrupted and writer.num_episodes >= target
        cleanup = [writer.close, lambda: finish(writer, root, complete), arm.disconnect, task.close,
                   lambda: release(held)]
        errors = []
        for step in cleanup:
            try:
                step()
            except BaseException as exc:  # noqa: BLE001 - the next steps run all the same
                errors.append(exc)
        if errors and failure is None:
            raise errors[0]
    wall = time.perf_counter() - wall0
    from robo.console import warn

    if interrupted and writer.root != root:
        warn(f"interrupted: {root} kept as it was (record.overwrite replaces it only once every episode is saved)")
    elif interrupted:
        warn(f"interrupted: kept {writer.num_episodes - first} new episodes in {root}")
    return {
        "episodes": writer.num_episodes - first,
        "total_episodes": writer.num_episodes,
        "frames": frames,
        "frames_per_s": round(frames / wall, 1) if wall > 0 else 0.0,
        "discarded_takes": discarded,
        "failed_kept": failed_kept,
        "interrupted": interrupted,
    }
