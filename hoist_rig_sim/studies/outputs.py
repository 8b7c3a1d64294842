"""A finished study's files besides the table: the grid as NetCDF, Sobol indices, plots.

- `results.nc` (grid studies): an xarray Dataset with one dimension per axis (coordinates: the
  axis values), one variable per metric and `status`; NetCDF 3 through scipy (engine='scipy').
- `sobol.json` (Sobol studies): first-order and total indices (SALib analyze) of `peak_accel`
  and `peak_displacement` per axis, with their 95 % confidence half-widths.
- plots (matplotlib, Agg): see `hoist_rig_sim.studies.plots`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from hoist_rig_sim.studies.cases import unit_problem
from hoist_rig_sim.studies.config import StudyConfig
from hoist_rig_sim.studies.metrics import METRICS
from hoist_rig_sim.studies.store import columns

__all__ = ['SOBOL_METRICS', 'grid_dataset', 'sobol_indices', 'write_extras']

SOBOL_METRICS = ('peak_accel', 'peak_displacement')


def grid_dataset(config: StudyConfig, frame: Any) -> Any:
    """The grid study's table as an xarray Dataset, one dimension per axis (C order)."""
    import xarray as xr

    dims = [axis.name for axis in config.axes]
    shape = [len(axis.values) for axis in config.axes]
    names = [name for name, _ in columns(config) if name not in dims and name != 'case']
    variables = {}
    for name in names:
        values = frame[name].to_numpy()
        if name == 'status':
            values = values.astype(str)
        elif values.dtype.kind == 'i':  # NetCDF 3 has no int64; counts and seeds fit int32
            values = values.astype(np.int32)
        variables[name] = (dims, values.reshape(shape))
    coords = {axis.name: list(axis.values) for axis in config.axes}
    dataset = xr.Dataset(variables, coords=coords)
    units = {metric.name: metric.unit for metric in METRICS}
    for name in names:
        if units.get(name):
            dataset[name].attrs['units'] = units[name]
    dataset.attrs['study'] = config.name
    return dataset


def sobol_indices(config: StudyConfig, frame: Any) -> dict[str, Any]:
    """S1 and ST (with confidence) of each of SOBOL_METRICS per axis; a reason if impossible."""
    from SALib.analyze import sobol

    problem = unit_problem(config)
    indices: dict[str, Any] = {}
    for name in SOBOL_METRICS:
        output = frame[name].to_numpy(dtype=float)
        if not np.all(np.isfinite(output)):
            indices[name] = {'error': 'faulted cases: no indices (every case needs a value)'}
            continue
        result = sobol.analyze(problem, output, calc_second_order=False, seed=config.seed)
        indices[name] = {
            axis: {
                'S1': _number(result['S1'][k]),
                'S1_conf': _number(result['S1_conf'][k]),
                'ST': _number(result['ST'][k]),
                'ST_conf': _number(result['ST_conf'][k]),
            }
            for k, axis in enumerate(problem['names'])
        }
    return indices


def _number(value: Any) -> float | None:
    number = float(value)
    return number if math.isfinite(number) else None


def write_extras(config: StudyConfig, frame: Any, folder: Path) -> list[Path]:
    """NetCDF (grid), Sobol indices (sobol) and the plots; the paths written."""
    from hoist_rig_sim.studies import plots

    written = []
    sobol = None
    if config.is_grid:
        path = folder / 'results.nc'
        temporary = path.with_name(f'.{path.name}.tmp')
        grid_dataset(config, frame).to_netcdf(temporary, engine='scipy')
        temporary.replace(path)
        written.append(path)
    elif config.sampling is not None and config.sampling.method == 'sobol':
        sobol = sobol_indices(config, frame)
        path = folder / 'sobol.json'
        path.write_text(json.dumps(sobol, indent=2), encoding='utf-8')
        written.append(path)
    written += plots.plot_study(config, frame, folder, sobol=sobol)
    return written
