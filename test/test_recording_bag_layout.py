"""rosbag2's rules for a bag's files, as BagWriter follows them."""

from __future__ import annotations

from pathlib import Path
import re

import pytest

from hoist_rig_sim.recording import BagWriter, RecordingError
from hoist_rig_sim.recording.bag_layout import option_error, split_due, storage_file_name

OPTIONS = {
    'metadata_version': 9,
    'compression': 'zstd',
    'chunk_size': 1024,
    'flush_interval_s': 0.5,
    'split_size': 0,
    'split_duration_s': 0.0,
}


def test_files_are_named_after_the_folder_and_numbered_from_0() -> None:
    assert storage_file_name(Path('/tmp/run_3'), 0) == 'run_3_0.mcap'
    assert storage_file_name(Path('run_3'), 12) == 'run_3_12.mcap'


def test_a_file_splits_at_its_size_or_past_its_duration_and_never_while_empty() -> None:
    due = {'split_size': 1000, 'split_duration_ns': 10, 'timestamp_ns': 100}
    assert not split_due(file_start_ns=None, file_bytes=10**6, **due)
    assert split_due(file_start_ns=95, file_bytes=1000, **due)
    assert not split_due(file_start_ns=95, file_bytes=999, **due)
    assert not split_due(file_start_ns=90, file_bytes=0, **due), 'exactly the duration: no'
    assert split_due(file_start_ns=89, file_bytes=0, **due)
    unlimited = {'split_size': 0, 'split_duration_ns': 0, 'timestamp_ns': 10**12}
    assert not split_due(file_start_ns=0, file_bytes=10**9, **unlimited)


@pytest.mark.parametrize(
    ('option', 'value', 'error'),
    [
        ('metadata_version', 7, 'metadata_version 7 is not one of'),
        ('compression', 'gzip', "compression 'gzip' is not one of"),
        ('chunk_size', 0, 'chunk_size must be positive, not 0'),
        ('flush_interval_s', -1.0, 'flush_interval_s must be positive, not -1.0'),
        ('split_size', -5, 'split_size must be 0 (no split) or positive, not -5'),
        ('split_duration_s', -0.5, 'split_duration_s must be 0 (no split) or positive, not -0.5'),
    ],
)
def test_a_bad_option_is_named_with_the_value_given(
    tmp_path: Path, option: str, value: object, error: str
) -> None:
    assert option_error(**{**OPTIONS, option: value}).startswith(error)  # type: ignore[arg-type]
    with pytest.raises(RecordingError, match='^bag .*: ' + re.escape(error)):
        BagWriter(tmp_path / 'bag', **{option: value})  # type: ignore[arg-type]
    assert not (tmp_path / 'bag').exists(), 'nothing is created for a refused option'


def test_good_options_are_accepted() -> None:
    assert option_error(**OPTIONS) is None  # type: ignore[arg-type]
