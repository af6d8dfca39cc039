"""Pictures, GIFs and the ``render`` command."""

from __future__ import annotations

import argparse
import json

import jax
import numpy as np
import pytest

pytest.importorskip("PIL")

from normrl.envs.drawing import NS_COLOURS
from normrl.envs.registry import make
from normrl.train.render_cli import add_render_parser


def test_frame_shows_world_and_norm_panel():
    env, params = make("Store3-v0")
    _, state = env.jit_reset(jax.random.key(0), params)
    state = state.replace(ns=np.asarray([1, 0, 2], np.int8))
    frame = env.render(state)
    assert frame.dtype == np.uint8 and frame.shape[2] == 3
    width = len(env.layout.rows[0]) * 28
    panel = frame[:, width:].reshape(-1, 3)
    for colour in NS_COLOURS.values():  # one square per norm state: n, f, v
        assert (panel == colour).all(axis=1).any()


def test_render_command_writes_a_planner_gif(tmp_path, capsys):
    from PIL import Image

    parser = argparse.ArgumentParser()
    add_render_parser(parser.add_subparsers())
    out = tmp_path / "episode.gif"
    args = parser.parse_args(["render", "Store3-v0", "--policy", "planner", "-o", str(out),
                              "--seed", "1"])
    assert args.handler(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["adhered"] and Image.open(out).n_frames == summary["frames"] > 1


def test_play_accepts_a_policy_function():
    from normrl.envs.recording import play

    env, params = make("Store3-v0", max_steps=5)
    frames, total, adhered = play(env, params, jax.random.key(0), lambda obs: 4, max_steps=10)
    assert len(frames) == 6 and not adhered and total == pytest.approx(-5e-4)
