"""A study's folder: the manifest, one Parquet part per finished batch, the merged table.

    DIR/study.json               what the study is (config digest, case count, batch layout)
    DIR/parts/batch-000012.parquet   the rows of batch 12, written when it finishes
    DIR/results.parquet, results.csv   every case in case order, when the study is complete

A part is written to a temporary name and renamed, so a killed study leaves whole parts only;
`--resume` runs the batches that have no part. The table is typed by `columns` (not inferred
from the rows), so that every part, and the table merged from parts of several runs, has the
same schema and the same bits as an uninterrupted run.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from hoist_rig_sim.model.parameters import PARAMETER_SCHEMAS
from hoist_rig_sim.studies.config import StudyConfig, StudyConfigError
from hoist_rig_sim.studies.metrics import METRICS

__all__ = ['StudyFolder', 'columns']

MANIFEST = 'study.json'
PARTS = 'parts'
RESULTS_PARQUET = 'results.parquet'
RESULTS_CSV = 'results.csv'
FORMAT_VERSION = 1


def columns(config: StudyConfig) -> list[tuple[str, str]]:
    """The results' columns and their types ('int64', 'float64', 'string'), in order."""
    typed = [('case', 'int64')]
    for axis in config.axes:
        schema = PARAMETER_SCHEMAS.get(axis.name)
        if schema is not None:
            kind = {int: 'int64', float: 'float64'}.get(schema.kind, 'string')
        else:
            kind = 'string' if axis.name in ('profile', 'speed_profile') else 'float64'
        typed.append((axis.name, kind))
    typed += [(metric.name, 'int64' if metric.integer else 'float64') for metric in METRICS]
    typed += [(metric.name, 'float64') for metric in config.metrics]
    typed += [('seed', 'int64'), ('status', 'string')]
    return typed


def arrow_schema(config: StudyConfig) -> Any:
    """The pyarrow schema of `columns(config)`."""
    import pyarrow as pa

    types = {'int64': pa.int64(), 'float64': pa.float64(), 'string': pa.string()}
    return pa.schema([(name, types[kind]) for name, kind in columns(config)])


class StudyFolder:
    """The output folder of one study (see the module's docstring)."""

    def __init__(self, path: str | Path, config: StudyConfig) -> None:
        self.path = Path(path)
        self.config = config
        self.parts = self.path / PARTS

    def create(self, layout: list[list[int]], cases: int) -> None:
        """Start a new study here: the folder must be missing or empty.

        Raises:
            StudyConfigError: the folder holds files already (named `--out`).
        """
        if self.path.exists() and any(self.path.iterdir()):
            raise StudyConfigError(
                '--out',
                f'--out {self.path}: exists and is not empty; give --resume to continue the '
                'study in it, or another folder',
            )
        self.parts.mkdir(parents=True, exist_ok=True)
        manifest = {
            'format': FORMAT_VERSION,
            'name': self.config.name,
            'config': str(self.config.path),
            'digest': self.config.digest,
            'cases': cases,
            'batches': layout,
        }
        _write_text(self.path / MANIFEST, json.dumps(manifest))

    def reopen(self, layout: list[list[int]], cases: int) -> list[list[int]]:
        """Continue the study here (--resume): its layout, checked against this config.

        Raises:
            StudyConfigError: no study in the folder, or one of another config.
        """
        path = self.path / MANIFEST
        try:
            manifest = json.loads(path.read_text(encoding='utf-8'))
        except (OSError, ValueError) as error:
            reason = getattr(error, 'strerror', None) or str(error)
            raise StudyConfigError(
                '--resume', f'--resume: no study to resume in {self.path}: {reason}'
            ) from None
        if manifest.get('digest') != self.config.digest or manifest.get('cases') != cases:
            raise StudyConfigError(
                '--resume',
                f'--resume: {self.path} holds a study of another configuration '
                f'({manifest.get("config")}, {manifest.get("cases")} cases); '
                'resume it with the CONFIG it was started with',
            )
        self.parts.mkdir(parents=True, exist_ok=True)
        return [list(batch) for batch in manifest['batches']]

    def part_path(self, number: int) -> Path:
        """The part file of batch `number`."""
        return self.parts / f'batch-{number:06d}.parquet'

    def finished(self) -> set[int]:
        """The batch numbers that have a part."""
        return {
            int(path.stem.removeprefix('batch-'))
            for path in self.parts.glob('batch-*.parquet')
            if path.stem.removeprefix('batch-').isdigit()
        }

    def write_part(self, number: int, rows: list[dict[str, Any]]) -> None:
        """Write a finished batch's rows (temporary file, then renamed)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        schema = arrow_schema(self.config)
        table = pa.Table.from_pylist(rows, schema=schema)
        final = self.part_path(number)
        temporary = final.with_name(f'.{final.name}.tmp')
        pq.write_table(table, temporary)
        os.replace(temporary, final)

    def merged(self) -> Any:
        """Every part's rows in case order, as one pyarrow Table."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        schema = arrow_schema(self.config)
        tables = [pq.read_table(self.part_path(n), schema=schema) for n in sorted(self.finished())]
        table = pa.concat_tables(tables) if tables else schema.empty_table()
        return table.sort_by('case')

    def write_results(self, table: Any) -> list[Path]:
        """results.parquet and results.csv of the merged table."""
        import pyarrow.parquet as pq

        parquet = self.path / RESULTS_PARQUET
        temporary = parquet.with_name(f'.{parquet.name}.tmp')
        pq.write_table(table, temporary)
        os.replace(temporary, parquet)
        csv = self.path / RESULTS_CSV
        _write_text(csv, table.to_pandas().to_csv(index=False, lineterminator='\n'))
        return [parquet, csv]


def _write_text(path: Path, text: str) -> None:
    temporary = path.with_name(f'.{path.name}.tmp')
    temporary.write_text(text, encoding='utf-8')
    os.replace(temporary, path)
