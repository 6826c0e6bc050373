"""`pick_place_multi`: the pick_place arm puts the named cube on the named pad.

K coloured cubes (`objects`) start at random, at least `cube_spacing` apart, in front of the arm;
flat grey pads (`targets`) lie to its sides. Each episode draws the goal, one cube and one pad
(uniformly), into its metadata: `{"object": "green", "target": "left", ...}`, what instructions
name. Success: the named cube released on the named pad. Any other cube released on a pad, or the
named one on another pad, ends the episode as a failure.

The scripted expert is pick_place's: the same keyframes, from the named cube to the named pad.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robo.dataset.features import ENV_STATE
from robo.env.pick_place.task import LIFTED, ArmTask, PickPlaceExpert
from robo.env.pick_place_multi import COLOURS
from robo.errors import RoboError

PAD_TOP = 0.002  # pads are drawn, not collided with: cubes rest on the table through them
RELEASE = 0.006  # the expert lets go with the cube's bottom this high above the pad
MOVED = 0.01  # realised(): a cube counts as moved beyond this distance from its start (m)
REACH_Z = 0.06  # episode_details' `reached`: the grip site this low (m) is going for a cube ...
REACH_XY = 0.02  # ... the one within this distance of it across the table (m), nearest first

CUBE = """
    <body name="cube_{name}" pos="0 0 {ch}">
      <freejoint name="cube_{name}"/>
      <geom name="cube_{name}" class="solid" type="box" size="{ch} {ch} {ch}" mass="0.03" rgba="{rgba}"/>
    </body>"""
PAD = """
    <geom name="pad_{name}" type="box" size="{ph} {ph} {pz}" pos="{x} {y} {pz}" rgba="0.5 0.5 0.53 1"/>"""
CAMERA = """\
    <camera name="top" pos="0.12 0 0.62" xyaxes="1 0 0 0 1 0" fovy="42"/>"""


class PickPlaceMultiEnv(ArmTask):
    model_name = "pick_place_multi"

    def scene_xml(self) -> str:
        c = self.cfg
        pads = "".join(PAD.format(name=n, ph=c.target_size / 2, pz=PAD_TOP / 2, x=x, y=y)
                       for n, (x, y) in zip(c.targets, c.target_centers, strict=True))
        cubes = "".join(CUBE.format(name=n, ch=c.cube_size / 2, rgba=" ".join(map(str, COLOURS[n])))
                        for n in c.objects)
        return CAMERA + pads + cubes

    def __init__(self, cfg, fast_visual: bool = True):
        super().__init__(cfg, fast_visual)
        c = self.cfg
        self.objects, self.targets = list(c.objects), list(c.targets)
        self._pads = [self.mj_id(mujoco.mjtObj.mjOBJ_GEOM, f"pad_{n}") for n in self.targets]
        self._geoms = [self.mj_id(mujoco.mjtObj.mjOBJ_GEOM, f"cube_{n}") for n in self.objects]
        adr = [self.free_joint(f"cube_{n}") for n in self.objects]
        self._qadr = np.array([a for a, _ in adr])
        self._vadr = np.array([v for _, v in adr])
        self._start = np.zeros((len(self.objects), 3))
        self._goal = (0, 0)  # (cube, pad) indices
        self._grip = self.mj_id(mujoco.mjtObj.mjOBJ_SITE, "grip")
        self._reach = np.full(len(self.objects), np.inf)

    @property
    def goal_variants(self) -> int:
        """Goals one scene can be told (record.instructions_per_scene): one per cube."""
        return len(self.objects)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._reach = np.full(len(self.objects), np.inf)  # nearest the low grip site came to each cube
        return super().reset(seed=seed, options=options)

    def step(self, action):
        out = super().step(action)
        grip = self.data.site_xpos[self._grip]
        if grip[2] < REACH_Z:
            d = np.linalg.norm(self.cube_positions()[:, :2] - grip[:2], axis=1)
            self._reach = np.minimum(self._reach, d)
        return out

    def episode_details(self) -> dict:
        """pick_place's, and `reached`: the cube the gripper came down to (its grip site below
        REACH_Z within REACH_XY of it; the nearest if several), None if none. It tells a policy
        that goes for the named cube and misses the grasp from one that goes for another cube."""
        i = int(np.argmin(self._reach))
        reached = self.objects[i] if self._reach[i] < REACH_XY else None
        return {**super().episode_details(), "reached": reached}

    # --- episode ------------------------------------------------------------------------------
    def _draw_cubes(self, rng: np.random.Generator) -> np.ndarray:
        """Cube centres (K, 2) at least cube_spacing apart: each drawn until it clears the others."""
        c = self.cfg
        for _ in range(100):
            xy: list[np.ndarray] = []
            for _ in range(500):
                p = np.array([rng.uniform(*c.cube_x), rng.uniform(*c.cube_y)])
                if all(np.linalg.norm(p - q) >= c.cube_spacing for q in xy):
                    xy.append(p)
                    if len(xy) == len(self.objects):
                        return np.array(xy)
        raise RoboError(f"env.cube_spacing={c.cube_spacing}: {len(self.objects)} cubes do not fit that far "
                        f"apart in env.cube_x={c.cube_x}, env.cube_y={c.cube_y}")

    def _randomize(self, rng: np.random.Generator) -> dict:
        c = self.cfg
        xy = self._draw_cubes(rng)
        yaws = rng.uniform(*c.cube_yaw, len(self.objects))
        pads = np.asarray(c.target_centers, float) + rng.uniform(-1, 1, (len(self.targets), 2)) * c.target_jitter
        cube, pad = int(rng.integers(len(self.objects))), int(rng.integers(len(self.targets)))
        # the same scene told another cube: the draws above are the same for every variant
        cube = (cube + int(self._reset_options.get("goal_variant", 0))) % len(self.objects)
        self.model.geom_pos[self._pads, :2] = pads
        for adr, p, yaw in zip(self._qadr, xy, yaws, strict=True):
            self.place_cube(adr, p, float(yaw))
        self.go_home()
        self._start = np.column_stack([xy, np.full(len(xy), c.cube_size / 2)])
        self._goal = (cube, pad)
        r = lambda v: round(float(v), 6)  # noqa: E731
        return {
            "object": self.objects[cube], "target": self.targets[pad],
            "cubes": {n: [r(p[0]), r(p[1]), r(yaw)] for n, p, yaw in zip(self.objects, xy, yaws, strict=True)},
            "pads": {n: [r(p[0]), r(p[1])] for n, p in zip(self.targets, pads, strict=True)},
        }

    # --- state --------------------------------------------------------------------------------
    @property
    def features(self) -> dict:
        feats = super().features
        if self.cfg.environment_state:
            names = [f"{n}.{v}" for n in self.objects for v in ("x", "y", "z", "sin4yaw", "cos4yaw")]
            names += [f"{n}_pad.{v}" for n in self.targets for v in ("x", "y")]
            feats[ENV_STATE] = {"dtype": "float32", "shape": [len(names)], "names": names}
        return feats

    def _observation(self) -> dict[str, np.ndarray]:
        obs = super()._observation()
        if self.cfg.environment_state:
            obs[ENV_STATE] = self.environment_state()
        return obs

    def environment_state(self) -> np.ndarray:
        """The cubes' x, y, z and yaw (as sin, cos of 4 yaw: a cube looks the same turned by 90
        degrees), in `objects` order, then the pads' centres."""
        q = self.data.qpos[self._qadr[:, None] + np.arange(3, 7)]  # (K, 4) w, x, y, z
        yaw = np.arctan2(2 * (q[:, 0] * q[:, 3] + q[:, 1] * q[:, 2]), 1 - 2 * (q[:, 2] ** 2 + q[:, 3] ** 2))
        cubes = np.column_stack([self.cube_positions(), np.sin(4 * yaw), np.cos(4 * yaw)])
        return np.concatenate([cubes.ravel(), self.pad_positions().ravel()]).astype(np.float32)

    def cube_positions(self) -> np.ndarray:
        """(K, 3) cube centres, in `objects` order."""
        return self.data.qpos[self._qadr[:, None] + np.arange(3)].copy()

    def pad_positions(self) -> np.ndarray:
        """(targets, 2) pad centres of this episode."""
        return self.model.geom_pos[self._pads, :2].copy()

    def pads_under(self, p: np.ndarray) -> np.ndarray:
        """For each cube centre, the index of the pad it rests on (centre over the pad, on the table), or -1."""
        d = np.abs(p[:, None, :2] - self.pad_positions()[None])  # (K, pads, 2)
        over = np.all(d < self.cfg.target_size / 2, axis=2)
        on = over & (p[:, 2] < self.cfg.cube_size * 0.75)[:, None]
        return np.where(on.any(axis=1), on.argmax(axis=1), -1)

    def _evaluate(self) -> tuple[bool, bool]:
        p = self.cube_positions()
        under = self.pads_under(p)
        failure = bool((p[:, 2] < -0.05).any())  # fell through the table
        success = False
        for i in np.flatnonzero(under >= 0):
            v = self.data.qvel[self._vadr[i]:self._vadr[i] + 3]
            if float(np.linalg.norm(v)) >= 0.02 or self.touches_fingers(self._geoms[i]):
                continue  # still moving or held: not placed yet
            if (int(i), int(under[i])) == self._goal:
                success = True
            else:
                failure = True  # a wrong cube, or the right one on a wrong pad
        return success and not failure, failure

    def realised(self, hand_path: list[list[float]]) -> dict:
        """The cube the episode put on a pad (the one moved furthest, if several) and that pad;
        else the cube moved furthest, with target None; {} if none moved more than 1 cm."""
        p = self.cube_positions()
        moved = np.linalg.norm(p - self._start, axis=1)
        under = self.pads_under(p)
        placed = np.flatnonzero(under >= 0)
        if len(placed):
            i = int(placed[np.argmax(moved[placed])])
            return {"object": self.objects[i], "target": self.targets[int(under[i])]}
        i = int(np.argmax(moved))
        return {"object": self.objects[i], "target": None} if moved[i] > MOVED else {}

    def instruction_choices(self) -> dict[str, list[str]]:
        return {"object": list(self.objects), "target": list(self.targets)}

    def watched_cube(self) -> tuple[int, int]:
        return int(self._qadr[self._goal[0]]), self._geoms[self._goal[0]]

    def failure_mode(self) -> str:
        """wrong_object (another cube put on a pad, or moved while the named one was not lifted) |
        wrong_target (the named cube on the other pad) | the single-cube modes of the named cube."""
        done = self.realised([])
        if done.get("object") not in (None, self.objects[self._goal[0]]):
            if done.get("target") is not None or self._max_lift < LIFTED:
                return "wrong_object"
        elif done.get("target") not in (None, self.targets[self._goal[1]]):
            return "wrong_target"
        return super().failure_mode()

    def expert(self) -> PickPlaceMultiExpert:
        return PickPlaceMultiExpert(self)


class PickPlaceMultiExpert(PickPlaceExpert):
    """pick_place's expert, taking the cube and pad the episode metadata names."""

    def reset(self, obs: dict, info: dict, rng: np.random.Generator | None = None,
              mode: str | None = None) -> None:
        meta = info["episode_metadata"]
        x, y, yaw = meta["cubes"][meta["object"]]
        # the grip site holds the cube 5 mm above its centre (pick_place's grasp height)
        drop_z = PAD_TOP + RELEASE + self.env.cfg.cube_size / 2 + 0.005
        self.plan(np.array([x, y]), float(yaw), np.asarray(meta["pads"][meta["target"]]), drop_z,
                  self.roll_offset(rng), self.approach_offset(rng))
