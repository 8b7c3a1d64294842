"""A study from its YAML to its folder: checked first, then run on Dask, then written out.

`prepare_study` does everything that can refuse the study (the YAML, every case, the output
folder) before any case runs; `execute_study` runs the batches left on a Dask client, and
when every case has a row writes the table, the grid, the plots and `summary.json`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import json
import os
from pathlib import Path
from typing import Any

from hoist_rig_sim.studies.batches import plan_batches
from hoist_rig_sim.studies.cases import StudyCase, build_cases
from hoist_rig_sim.studies.cluster import describe
from hoist_rig_sim.studies.config import StudyConfig, load_study
from hoist_rig_sim.studies.progress import Progress
from hoist_rig_sim.studies.runner import RunOutcome, run_batches
from hoist_rig_sim.studies.store import StudyFolder

__all__ = ['PreparedStudy', 'execute_study', 'prepare_study']

SUMMARY = 'summary.json'


@dataclass
class PreparedStudy:
    """A checked study, its cases, its folder and its batch layout, nothing run yet."""

    config: StudyConfig
    cases: list[StudyCase]
    folder: StudyFolder
    layout: list[list[int]]
    resumed: bool

    @property
    def pending_cases(self) -> int:
        """Cases without a row yet."""
        done = self.folder.finished()
        return sum(len(batch) for n, batch in enumerate(self.layout) if n not in done)


def prepare_study(
    config_path: str | Path, out: str | Path, *, resume: bool = False
) -> PreparedStudy:
    """Read and check the study, build every case, open its folder (nothing runs).

    Raises:
        StudyFileError: the YAML cannot be read (a usage error).
        ParameterError (StudyConfigError among them): a refused value, an existing folder
            without `resume`, or a folder holding another study.
    """
    config = load_study(config_path)
    cases = build_cases(config)
    layout = plan_batches(cases, config.batch_size)
    folder = StudyFolder(out, config)
    if resume:
        layout = folder.reopen(layout, len(cases))
    else:
        folder.create(layout, len(cases))
    return PreparedStudy(config, cases, folder, layout, resume)


def execute_study(study: PreparedStudy, client: Any, progress: Progress) -> dict[str, Any]:
    """Run what is left on `client`'s cluster; the summary (also written to summary.json).

    The results' files are written only when every case has a row; `completed` < `cases` in
    the summary says that the study is not complete (interrupted, or a batch Dask gave up).
    """
    cluster = describe(client)
    outcome = run_batches(client, study.config, study.cases, study.layout, study.folder, progress)
    outputs: list[str] = []
    faulted = 0
    if outcome.completed_cases == len(study.cases) and not outcome.failed:
        from hoist_rig_sim.studies.outputs import write_extras

        table = study.folder.merged()
        written = study.folder.write_results(table)
        frame = table.to_pandas()
        faulted = int((frame['status'] != 'ok').sum())
        written += write_extras(study.config, frame, study.folder.path)
        outputs = [path.name for path in written]
    summary = _summary(study, outcome, asdict(cluster), outputs, faulted)
    path = study.folder.path / SUMMARY
    temporary = path.with_name(f'.{path.name}.tmp')
    temporary.write_text(json.dumps(summary, indent=2) + '\n', encoding='utf-8')
    os.replace(temporary, path)
    return summary


def _summary(
    study: PreparedStudy,
    outcome: RunOutcome,
    cluster: dict[str, Any],
    outputs: list[str],
    faulted: int,
) -> dict[str, Any]:
    return {
        'name': study.config.name,
        'config': str(study.config.path),
        'cases': len(study.cases),
        'completed': outcome.completed_cases,
        'faulted': faulted,
        'batches': len(study.layout),
        'ran_batches': outcome.ran_batches,
        'retried_batches': outcome.retried_batches,
        'failed_batches': {str(number): why for number, why in sorted(outcome.failed.items())},
        'interrupted': outcome.interrupted,
        'resumed': study.resumed,
        'scheduler': cluster,
        'wall_seconds': round(outcome.wall_seconds, 4),
        'compute_seconds': round(outcome.compute_seconds, 4),
        'outputs': outputs,
    }
