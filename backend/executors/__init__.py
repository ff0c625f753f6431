"""Where jobs run: an JobExecutor runs JobSpecs and reports Events; run_job is the work itself."""

from .base import Event, JobExecutor, JobSpec
from .local import LocalJobExecutor

__all__ = ["Event", "JobExecutor", "JobSpec", "LocalJobExecutor"]
