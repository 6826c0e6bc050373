"""vla's entity tokens: observation.environment_state read as one token per named object."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml
from policy_helpers import fit, mean_over
from robo_testing import tiny_policy

from robo.errors import RoboError
from robo.policy import make_policy
from robo.policy.vla.entities import EntityTokens, entity_layout, name_features

COLOURS = ["red", "green", "blue"]
NAMES = [f"{c}.{v}" for c in COLOURS for v in "xy"] + ["left_pad.x", "left_pad.y"]
FEATS = {"observation.state": {"dtype": "float32", "shape": [2]},
         "observation.environment_state": {"dtype": "float32", "shape": [8], "names": NAMES},
         "action": {"dtype": "float32", "shape": [2]}}
STATS = {k: {"mean": [0.0] * n, "std": [1.0] * n, "min": [-1.0] * n, "max": [1.0] * n}
         for k, n in (("observation.state", 2), ("observation.environment_state", 8), ("action", 2))}


def test_the_names_say_the_entities():
    layout = entity_layout(FEATS["observation.environment_state"])
    assert layout == [("red", [0, 1]), ("green", [2, 3]), ("blue", [4, 5]), ("left_pad", [6, 7])]
    # LeRobot's other spelling of names
    assert entity_layout({"shape": [2], "names": {"axes": ["a.x", "b.x"]}}) == [("a", [0]), ("b", [1])]


@pytest.mark.parametrize("feature, message", [
    (None, "does not read observation.environment_state"),
    ({"shape": [2], "names": ["red.x", "redy"]}, "field 'redy' is not named entity.field"),
    ({"shape": [3], "names": ["red.x", "red.y"]}, "do not name its 3 fields"),
    ({"shape": [2]}, "do not name its 2 fields"),
])
def test_unusable_names_are_one_line_errors(feature, message):
    with pytest.raises(RoboError, match=message) as err:
        entity_layout(feature)
    assert "\n" not in str(err.value)


def test_a_dataset_without_environment_state_is_a_one_line_error():
    feats = {k: v for k, v in FEATS.items() if k != "observation.environment_state"}
    stats = {k: v for k, v in STATS.items() if k != "observation.environment_state"}
    with pytest.raises(RoboError, match="environment_state=true: the dataset has no observation.environment_state"):
        make_policy(tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True), feats, stats)


def test_entity_tokens_need_the_policy_to_read_the_environment_state():
    with pytest.raises(RoboError, match="entity_tokens: the policy does not read observation.environment_state "
                       r"\(set policy.environment_state=true"):
        make_policy(tiny_policy("vla", cameras=[], entity_tokens=True), FEATS, STATS)


def test_each_token_reads_its_own_entity_only():
    policy = make_policy(tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True), FEATS, STATS)
    assert policy.entity_tokens.entities == ["red", "green", "blue", "left_pad"]
    assert policy.state_in.in_features == 2  # the arm's state token no longer carries the objects
    state = torch.randn(4, 8)
    moved = state.clone()
    moved[:, 2:4] += 1.0  # the green cube moves
    a, b = policy.entity_tokens(state, policy.lang_in), policy.entity_tokens(moved, policy.lang_in)
    changed = (a - b).abs().amax(dim=(0, 2))
    assert changed[1] > 1e-3 and torch.all(changed[[0, 2, 3]] == 0), changed
    # each token also carries its name as the language encoder reads it: red and blue differ at rest
    still = policy.entity_tokens(torch.zeros(1, 8), policy.lang_in)[0]
    assert (still[0] - still[2]).abs().max() > 1e-3


def nearest_told(steps: int, seed: int = 0, **values) -> float:
    """vla with entity tokens trained `steps` steps on: the objects' positions in
    observation.environment_state, the instruction names one, the chunk goes to it. The share of
    fresh draws whose first action is nearest the named object."""
    torch.manual_seed(seed)
    cfg = tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, **values)
    t, h = cfg.n_obs_steps, len(cfg.action_delta_indices())

    def draw(b):
        pos, named = torch.rand(b, 4, 2) * 2 - 1, torch.randint(0, 3, (b,))
        return pos, named, [f"put the {COLOURS[i]} cube on the left pad" for i in named]

    def batch():
        pos, named, tasks = draw(64)
        goal = pos[torch.arange(64), named]
        return {"observation.state": torch.zeros(64, t, 2),
                "observation.environment_state": pos.flatten(1)[:, None].expand(64, t, 8),
                "action": goal[:, None].expand(64, h, 2).clone(),
                "action_is_pad": torch.zeros(64, h, dtype=torch.bool), "task": tasks}

    policy = fit(make_policy(cfg, FEATS, STATS), batch, steps)
    pos, named, tasks = draw(200)
    obs = {"observation.state": torch.zeros(200, 2), "observation.environment_state": pos.flatten(1), "task": tasks}
    first = policy.eval().predict_action_chunk(obs, torch.Generator().manual_seed(0))[:, 0]
    nearest = (first[:, None] - pos[:, :3]).norm(dim=2).argmin(1)
    return float((nearest == named).float().mean())


def test_vla_with_entity_tokens_goes_to_the_object_it_is_told():
    assert nearest_told(250) >= 0.8


def test_grounding_scores_the_named_object_above_the_others_in_every_phrasing():
    from robo.policy.language import LanguageEncoder
    from robo.policy.vla.entities import name_words

    layout = [("red", [0]), ("green", [1]), ("blue", [2]), ("left_pad", [3]), ("right_pad", [4])]
    language = LanguageEncoder("all-MiniLM-L6-v2")
    tokens = EntityTokens(layout, name_features(language, layout), 8, name_words(language, layout))
    cfg = yaml.safe_load((Path(__file__).resolve().parents[2] / "conf/env/pick_place_multi.yaml").read_text())
    for template in cfg["instructions"] + cfg["heldout_instructions"]:  # held-out phrasings too
        for cube in COLOURS:
            for pad in ("left", "right"):
                feats, mask = language([template.format(object=cube, target=pad)])
                score = tokens.match(feats, mask)[0]
                named, named_pad = COLOURS.index(cube), 3 if pad == "left" else 4
                assert all(score[named] > score[i] + 0.2 for i in range(3) if i != named), (template, score)
                assert score[named_pad] > score[7 - named_pad], (template, score)  # pads share "pad": closer
    feats, mask = language([""])  # told nothing: no word matches
    assert torch.equal(tokens.match(feats, mask), torch.zeros(1, 5))


def test_grounded_entity_tokens_learn_the_choice_in_fewer_steps():
    """At 60 steps, before attention alone has learnt which token the instruction names (plain: 0.30-0.43
    over seeds 0-9, chance 1/3). Grounded: 0.34-0.77 per seed, ahead of plain on every one of ten seeds
    by 0.02-0.47; the mean of five seeds led by 0.20 and 0.22 on two sets of five (broken grounding: 0)."""
    got = mean_over(lambda seed: {"grounded": nearest_told(60, seed, entity_grounding=True),
                                  "plain": nearest_told(60, seed)}, range(5))
    assert got["grounded"] >= 0.45 and got["grounded"] >= got["plain"] + 0.1, got


def test_grounding_without_entity_tokens_is_a_config_error():
    from robo.errors import ConfigError

    with pytest.raises(ConfigError, match="entity_grounding.*set entity_tokens true too"):
        tiny_policy("vla", cameras=[], entity_grounding=True)


def test_entity_tokens_with_a_backbone_is_a_config_error():
    from robo.errors import ConfigError

    with pytest.raises(ConfigError, match="entity_tokens.*set entity_tokens false with backbone.path"):
        tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, backbone={"path": "/nowhere"})


def test_without_instruction_tokens_the_grounding_alone_tells_the_object():
    """instruction_tokens: false keeps the instruction's tokens out of the prefix (the arm's state
    token and the entity tokens only), and grounded vla still learns which object it is told."""
    cfg = tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, entity_grounding=True,
                      instruction_tokens=False)
    policy = make_policy(cfg, FEATS, STATS)
    obs = {"observation.state": torch.zeros(2, 1, 2), "observation.environment_state": torch.zeros(2, 1, 8)}
    prefix, pad = policy.encode_prefix(obs, {"task": ["put the red cube on the left pad", ""]})
    assert prefix.shape[1] == 1 + 4 and not pad.any()
    # at 100 steps 0.88-0.94 over seeds 0-4 (at 60 it spread 0.45-0.84); told nothing: chance, 1/3
    told = nearest_told(100, entity_grounding=True, instruction_tokens=False)
    assert told >= 0.7, told


def test_no_instruction_tokens_without_grounding_is_a_config_error():
    from robo.errors import ConfigError

    with pytest.raises(ConfigError, match="instruction_tokens.*nothing that reads the instruction"):
        tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, instruction_tokens=False)


PAD_NAMES = [f"{e}.{v}" for e in (*COLOURS, "left_pad", "right_pad") for v in "xy"]
PAD_FEATS = {**FEATS, "observation.environment_state": {"dtype": "float32", "shape": [10], "names": PAD_NAMES}}
PAD_STATS = {**STATS, "observation.environment_state": {"mean": [0.0] * 10, "std": [1.0] * 10,
                                                        "min": [-1.0] * 10, "max": [1.0] * 10}}
TOLD_PAD = ["put the red cube on the {} pad", "place the red block onto the {} target"]


def nearest_pad_told(steps: int, seed: int = 0, **values) -> tuple[float, float]:
    """Grounded vla without instruction tokens, trained `steps` steps to go to the pad the
    instruction names (left or right; two phrasings). The share of fresh draws whose first action is
    nearest the named pad: in the training phrasings, and in a held-out one."""
    torch.manual_seed(seed)
    cfg = tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, entity_grounding=True,
                      instruction_tokens=False, **values)
    t, h = cfg.n_obs_steps, len(cfg.action_delta_indices())

    def draw(b, phrasings):
        pos, named = torch.rand(b, 5, 2) * 2 - 1, torch.randint(0, 2, (b,))
        return pos, named, [phrasings[i % len(phrasings)].format(("left", "right")[n]) for i, n in enumerate(named)]

    def batch():
        pos, named, tasks = draw(64, TOLD_PAD)
        goal = pos[torch.arange(64), 3 + named]
        return {"observation.state": torch.zeros(64, t, 2),
                "observation.environment_state": pos.flatten(1)[:, None].expand(64, t, 10),
                "action": goal[:, None].expand(64, h, 2).clone(),
                "action_is_pad": torch.zeros(64, h, dtype=torch.bool), "task": tasks}

    policy = fit(make_policy(cfg, PAD_FEATS, PAD_STATS), batch, steps).eval()
    shares = []
    for phrasings in (TOLD_PAD, ["the {} pad needs the red block"]):
        pos, named, tasks = draw(200, phrasings)
        obs = {"observation.state": torch.zeros(200, 2), "observation.environment_state": pos.flatten(1),
               "task": tasks}
        first = policy.predict_action_chunk(obs, torch.Generator().manual_seed(0))[:, 0]
        shares.append(float(((first[:, None] - pos[:, 3:]).norm(dim=2).argmin(1) == named).float().mean()))
    return shares[0], shares[1]


def test_contrast_tells_the_pads_apart_by_the_word_their_names_do_not_share():
    from robo.policy.language import LanguageEncoder
    from robo.policy.vla.entities import name_kinds, name_words

    layout = [("red", [0]), ("green", [1]), ("blue", [2]), ("left_pad", [3]), ("right_pad", [4])]
    language = LanguageEncoder("all-MiniLM-L6-v2")
    distinct, same = name_kinds(language, layout)
    # the colours are one kind, the pads another; "pad" is not scored
    assert same.tolist() == [[i // 3 == j // 3 for j in range(5)] for i in range(5)]
    assert distinct.sum(1).tolist() == [1] * 5
    tokens = EntityTokens(layout, name_features(language, layout), 8, name_words(language, layout),
                          (distinct, same))
    cfg = yaml.safe_load((Path(__file__).resolve().parents[2] / "conf/env/pick_place_multi.yaml").read_text())
    for template in cfg["instructions"] + cfg["heldout_instructions"]:
        for cube in COLOURS:
            for pad in ("left", "right"):
                feats, mask = language([template.format(object=cube, target=pad)])
                share = tokens.share(feats, mask)[0]
                named_pad = 3 if pad == "left" else 4
                assert share[COLOURS.index(cube)] > 0.95 and share[named_pad] > 0.75, (template, share)
                assert torch.allclose(share[:3].sum(), torch.tensor(1.0)) and torch.allclose(share[3:].sum(),
                                                                                             torch.tensor(1.0))
    feats, mask = language([""])  # told nothing: uniform within each kind
    assert torch.allclose(tokens.share(feats, mask)[0], torch.tensor([1 / 3] * 3 + [0.5] * 2))


def test_contrast_learns_which_pad_it_is_told_where_the_mean_does_not():
    """Without instruction tokens the pads' mean scores differ by half of left against right; the
    contrast's share learns the pad at 60 steps, in a held-out phrasing too."""
    def figure(seed):
        (plain, plain_held), (contrast, contrast_held) = (nearest_pad_told(60, seed, grounding_contrast=c)
                                                          for c in (False, True))
        return {"plain": max(plain, plain_held), "contrast": min(contrast, contrast_held)}

    # per seed 0-4: the contrast 0.86-0.93 in either phrasing, the mean score 0.46-0.51 (chance 1/2)
    got = mean_over(figure, [0, 1, 2])
    assert got["contrast"] >= 0.8 and got["contrast"] >= got["plain"] + 0.2, got


def test_contrast_without_grounding_is_a_config_error():
    from robo.errors import ConfigError

    with pytest.raises(ConfigError, match="grounding_contrast.*set entity_grounding true too"):
        tiny_policy("vla", cameras=[], entity_tokens=True, environment_state=True, grounding_contrast=True)
