"""Many jobs, and one long render, on a pool of processes or a Ray cluster.

A *plan* (TOML) is a base scene, a sweep of scene keys and the outputs of each job;
:func:`load_plan` checks it whole, :func:`run_plan` runs its jobs on an executor
(``"local"``: processes on this machine; ``"ray"``: a Ray cluster) into an output folder
with a manifest (:func:`read_manifest`) that makes a rerun resume. :func:`render_segments`
splits one render into frame ranges rendered in parallel and joined without re-encoding.
Every frame is a pure function of the scene and the time, so neither depends on how the
work is split. docs/cluster.md is the user's guide.

``import leafwind`` does not import this package; Ray is imported only when the ``ray``
executor is asked for (``pip install 'leafwind[cluster]'``).
"""

from leafwind.batch._executors import EXECUTORS, LocalExecutor, RayExecutor, make_executor
from leafwind.batch._manifest import Manifest, read_manifest
from leafwind.batch._plan import Job, Plan, Resources, job_scene, job_scene_text, load_plan
from leafwind.batch._run import BatchProgress, BatchResult, run_plan
from leafwind.batch._segments import SegmentResult, render_segments

__all__ = ["EXECUTORS", "BatchProgress", "BatchResult", "Job", "LocalExecutor", "Manifest",
           "Plan", "RayExecutor", "Resources", "SegmentResult", "job_scene", "job_scene_text",
           "load_plan", "make_executor",
           "read_manifest", "render_segments", "run_plan"]
