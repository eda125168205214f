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

"""The shipped side-view models on what they cannot see: a body of revolution turned on the
turntable gives the same view at every pose, so any yaw is a guess, and the confidence must say so
(issue 15, item 4)."""

import numpy as np
import pytest

from ros2_circlat.estimator import Estimator
from ros2_circlat.inverse import inverse_estimate, observability
from ros2_circlat.resources import model_for_elevation


@pytest.fixture(scope="module")
def n4_views(tmp_path_factory):
    """Freshly rendered N4 (70 degree) crops, as `circlat data apc-proc` makes them: the six lathe
    profiles (seed 21: shapes, sizes and colours no model was trained on) and three catalogue objects,
    4 turntable poses each."""
    pytest.importorskip("pybullet")
    from ros2_circlat.data.apc import build_apc_proc
    from ros2_circlat.data.synth import render_scans

    d = render_scans(
        tmp_path_factory.mktemp("n4") / "scan", n_objects=3, revolution=6, cameras="4", poses=4, seed=21,
        workers=1, progress=False,
    )  # fmt: skip
    ps = build_apc_proc(d, "N4", poses=4, n_test=1, progress=False)[4]
    rev = np.array([o.startswith("rev_") for o in ps.objects])
    return ps.images[rev], ps.images[~rev]


def published(est, objects):
    """The published confidence and the unobservable flag (as the node computes them, the checkpoint's
    ``observable_min`` included) of every pair of distinct poses of each object, and each view's
    observability."""
    conf, flags, obs = [], [], []
    for views in objects:
        z = est.encode(list(views))
        i, j = np.where(~np.eye(len(views), dtype=bool))
        res = inverse_estimate(z[i], z[j], temperature=est.temperature, observable_min=est.cfg.observable_min)
        conf.append(res.confidence)
        flags.append(res.unobservable)
        obs.append(observability(z))
    return np.concatenate(conf), np.concatenate(flags), np.concatenate(obs)


def test_the_70_degree_model_flags_a_body_of_revolution_and_not_other_objects(n4_views):
    """Measured on these renders with the shipped circlat_n4.pt (observable_min 0.7): bodies of
    revolution observability median 0.462 (max 0.689), every pair flagged, confidence 0; the three
    catalogue objects observability min 0.844, no pair flagged, confidence median 0.942. The same
    network without the check publishes a median confidence of 0.992 for the bodies of revolution."""
    rev, other = n4_views
    est = Estimator(model_for_elevation(70.0)[1])
    assert est.cfg.observable_min == pytest.approx(0.7)
    c_rev, f_rev, o_rev = published(est, rev)
    c_other, f_other, o_other = published(est, other)
    assert np.median(o_rev) < 0.6 and o_other.min() > 0.75
    assert f_rev.mean() >= 0.8 and np.median(c_rev) == 0.0
    assert not f_other.any() and np.median(c_other) > 0.8
