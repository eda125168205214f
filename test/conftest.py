# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

import functools
import os
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
COIL20 = Path(os.environ.get("CIRCLAT_COIL20", SHARED / "data" / "coil-20"))
REAL_BAGS = Path(os.environ.get("CIRCLAT_REAL_BAGS", SHARED / "data" / "rosbag2-real"))

# Where ../shared is absent the real-data tests skip; under CI=true they run, and fail, instead.
IN_CI = os.environ.get("CI", "").lower() == "true"
needs_coil20 = pytest.mark.skipif(
    not COIL20.is_dir() and not IN_CI, reason=f"{COIL20} not present (opt-in real-data test)"
)
needs_real_bags = pytest.mark.skipif(not REAL_BAGS.is_dir() and not IN_CI, reason=f"{REAL_BAGS} not present (opt-in)")


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory):
    """A tiny model trained for a few hundred steps on procedural shapes (~10 s), shared by tests."""
    from ros2_circlat.training.train import TrainConfig, train

    out = tmp_path_factory.mktemp("ckpt") / "tiny.pt"
    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model={"image_size": 32, "width": 16, "hidden": 128},
        loss={"lambda_shift": 1.0},
        batch_size=32,
        lr=2e-3,
        steps=300,
        eval_every=150,
        ckpt_every=300,
        out=str(out),
        seed=0,
    )
    train(cfg, progress=False, log=lambda *a: None)
    return out


def tiny_centred_run(out, mask_width: int = 12, **settings):
    """The tiny centred model's training run on procedural shapes (12 x 36 poses, 32 px), every image
    offset, scaled and lit on its own; ``settings``: the rest of its TrainConfig (lr, steps, seed, a
    later stage's init_from and train_only)."""
    from ros2_circlat.training.train import TrainConfig, train

    model = {"preset": "centred", "image_size": 32, "width": 8, "hidden": 64, "mask_width": mask_width}
    cfg = TrainConfig(
        data="procedural",
        procedural={"n_objects": 12, "poses": 36, "size": 32, "seed": 0},
        model=model,
        perturb={"offset": 0.10, "scale": 0.15, "gain": 0.2},
        sources={"pad": 1.6},
        batch_size=32,
        eval_every=10**6,
        ckpt_every=10**6,
        out=str(out),
        threads=2,
        **settings,
    )
    train(cfg, progress=False, log=lambda *a: None)


@pytest.fixture(scope="session")
def tiny_centred(tmp_path_factory):
    """A tiny centred model trained on procedural shapes with every image offset and scaled on its own
    (250 steps, ~25 s), shared by the training-stage and bench tests."""
    out = tmp_path_factory.mktemp("centred") / "tiny_centred.pt"
    loss = {"lambda_shift": 1.0, "lambda_1": 0.1, "lambda_2": 0.1}
    tiny_centred_run(out, loss=loss, teacher=(0.3, 0.6), lr=3e-3, steps=250, seed=0)
    return out


def pytest_configure(config):
    # each test run gets its own DDS domain and stays on this host, so parallel runs never meet
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


def pytest_unconfigure(config):
    """The Fast DDS files that killed test processes left in /dev/shm go with the run (files whose lock
    no process holds; a live participant's, the user's or a parallel run's, stay). The tests pass with
    such files present: a run does not clean them first."""
    from ros2_circlat.node.shm import clean_stale

    clean_stale(min_age_s=0.0)


@pytest.fixture(scope="session")
def procedural_set():
    from ros2_circlat.data.procedural import make_procedural

    return make_procedural(n_objects=12, poses=36, size=32, seed=0)


@pytest.fixture
def harness_factory(tiny_checkpoint):
    """Nodes under test over real DDS (rosharness.Harness, namespace /circlat) on the tiny model."""
    from rosharness import Harness

    made = []

    def make(**params):
        h = Harness(
            {
                "model_path": str(tiny_checkpoint),
                "reliable": True,
                "qos_depth": 1000,
                "diagnostics_period": 0.2,
                **params,
            }
        )
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def shipped_on_robot_pairs(settings: dict, n: int = 100, seed: int = 0):
    """The shipped default on the robot level's n pairs of unseen COIL-20 objects 11-20 (unseen texture
    photographs, each view perturbed on its own), one pass and with the inference ``settings``
    (InferenceSettings fields): (pairs, the one pass's angle_error_summary of the sub-bin readout, the
    setting's LatentMethod output)."""
    import copy

    from ros2_circlat.bench.robustness import LatentMethod

    model, pairs, one = _shipped_one_pass_on_robot_pairs(n, seed)
    tuned = copy.deepcopy(model)
    tuned.cfg.inference = tuned.cfg.with_inference(**settings).inference  # the encoder shares the config
    return pairs, one, LatentMethod(tuned)(pairs)


@functools.cache  # the same pairs and one pass for every setting: about 5 s each
def _shipped_one_pass_on_robot_pairs(n: int, seed: int):
    from ros2_circlat.bench.robustness import LatentMethod, coil_pairs
    from ros2_circlat.checkpoint import load_checkpoint
    from ros2_circlat.data.perturb import ROBOT
    from ros2_circlat.data.textures import coil_sources, texture_bank
    from ros2_circlat.metrics import angle_error_summary
    from ros2_circlat.resources import default_model_path

    model, _ = load_checkpoint(default_model_path())
    pairs = coil_pairs(coil_sources(str(COIL20), objects=list(range(11, 21))), ROBOT, n, seed, texture_bank("test"))
    one = angle_error_summary(pairs.alpha, LatentMethod(model)(pairs)["subbin"])
    return model, pairs, one
