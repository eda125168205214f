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
def side_views(tmp_path_factory):
    """Freshly rendered N2 (30 degree), N3 (50 degree) and N4 (70 degree) crops, as `circlat data apc-proc` makes them:
    the six lathe profiles (seed 21: shapes, sizes and colours no model was trained on) and three
    catalogue objects, 4 turntable poses each: {camera: (bodies of revolution, other objects)}."""
    pytest.importorskip("pybullet")
    from ros2_circlat.data.apc import build_apc_proc
    from ros2_circlat.data.synth import render_scans

    d = render_scans(
        tmp_path_factory.mktemp("side") / "scan", n_objects=3, revolution=6, cameras="2,3,4", poses=4, seed=21,
        workers=1, progress=False,
    )  # fmt: skip
    out = {}
    for cam, ps in build_apc_proc(d, "N2,N3,N4", poses=4, n_test=1, progress=False).items():
        rev = np.array([o.startswith("rev_") for o in ps.objects])
        out[cam] = (ps.images[rev], ps.images[~rev])
    return out


def published(est, objects):
    """The published confidence and the unobservable flag (as the node computes them, the checkpoint's
    ``observable_min`` included) of every pair of distinct poses of each object, and each view's
    observability."""
    conf, flags, obs = [], [], []
    for views in objects:
        z = est.encode(list(views))
        i, j = np.where(~np.eye(len(views), dtype=bool))
        res = inverse_estimate(z[i], z[j], temperature=est.temperature, observable_min=est.cfg.inference.observable_min)
        conf.append(res.confidence)
        flags.append(res.unobservable)
        obs.append(observability(z))
    return np.concatenate(conf), np.concatenate(flags), np.concatenate(obs)


# measured on these renders with the shipped models (their observable_min): the bodies of revolution's
# observability median (max: N4 0.689, N3 0.664, N2 0.745) and the share of their pairs flagged, the
# catalogue objects' minimum observability and their pairs' median confidence
MEASURED = {
    4: {"elevation": 70.0, "observable_min": 0.7, "rev_median": 0.462, "rev_flagged": 1.0,
        "other_min": 0.844, "other_confidence": 0.942},
    3: {"elevation": 50.0, "observable_min": 0.65, "rev_median": 0.501, "rev_flagged": 0.833,
        "other_min": 0.845, "other_confidence": 0.787},
    2: {"elevation": 30.0, "observable_min": 0.6, "rev_median": 0.540, "rev_flagged": 0.5,
        "other_min": 0.886, "other_confidence": 0.642},
}  # fmt: skip


@pytest.mark.parametrize("camera", [4, 3, 2])
def test_the_side_models_flag_a_body_of_revolution_and_not_other_objects(side_views, camera):
    """The 70-degree model (circlat_n4.pt, observable_min 0.7), the 50-degree one (circlat_n3.pt,
    0.65) and the 30-degree one (circlat_n2.pt, 0.6) on fresh renders: the body-of-revolution pairs
    flagged (confidence 0), no catalogue pair. The
    same N4 network without the check publishes a median confidence of 0.992 for the bodies of
    revolution (docs/experiments.md "Bodies of revolution")."""
    m = MEASURED[camera]
    rev, other = side_views[camera]
    est = Estimator(model_for_elevation(m["elevation"])[1])
    assert est.cfg.inference.observable_min == pytest.approx(m["observable_min"])
    c_rev, f_rev, o_rev = published(est, rev)
    c_other, f_other, o_other = published(est, other)
    # the medians sit between the measured values and the threshold
    assert np.median(o_rev) < (m["rev_median"] + m["observable_min"]) / 2
    assert o_other.min() > (m["other_min"] + m["observable_min"]) / 2
    # N4: all 6 profiles flagged, at least 5 required; N3: 5 of 6 (one profile reaches 0.664 on the
    # 0.65 threshold), at least 4 required; N2: 3 of 6 (its held-out set: 12 of 12), at least 2
    assert f_rev.mean() >= m["rev_flagged"] - 0.2 and (c_rev[f_rev] == 0.0).all()
    assert not f_other.any() and np.median(c_other) > m["other_confidence"] - 0.2
