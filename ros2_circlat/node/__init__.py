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


"""The ROS side: the lifecycle node (:mod:`.lifecycle`) and what it wires together.

:mod:`.declare` declares the parameters of :data:`~ros2_circlat.params.PARAMS`, :mod:`.inputs` decodes,
crops (with :mod:`ros2_circlat.pipeline`'s steps) and pairs (:mod:`.pairing`) what the subscriptions
hand over, :class:`~.worker.LatestOnlyWorker` runs :class:`~.jobs.Pipeline` on the newest pair (which
calls :class:`~ros2_circlat.pipeline.PairPipeline`), :mod:`.outputs` publishes, :mod:`.diagnostics` and
:mod:`.stats` report. :mod:`.main` is the process around the node (arguments, start-up errors,
signals); :mod:`.client` asks a running node (``circlat ask``), :mod:`.demo` plays a bag into one.
Run it with ``circlat_node``, ``ros2 run ros2_circlat circlat_node`` or ``python -m ros2_circlat.node``.
"""
