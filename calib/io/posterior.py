"""One law's posterior draws with their chains, and its netCDF file ``posterior_<law>.nc``.

The file is ArviZ's InferenceData layout (netCDF4 groups, each an xarray dataset with
the dimensions ``chain`` and ``draw`` first), written with h5netcdf and read back with
h5py, so neither writing nor reading it imports ArviZ or xarray:
``arviz.from_netcdf("posterior_II.nc")`` gives the InferenceData, and ``az.summary``,
``az.plot_trace`` and, where the data give each point's ln L, ``az.loo`` work on it.

Groups (each variable SI, shape (chain, draw, ...)):

* ``posterior`` -- every sampled parameter by name (physical values, not log10);
* ``sample_stats`` -- ``lp`` (ln posterior), ``total_log_likelihood`` (the sum of
  the pointwise terms, or ln L where there are none), ``log_prior``;
* ``log_likelihood`` -- each point's ln L, one variable per observable that gives it
  (absent when none does: ``az.loo`` then has nothing to work on);
* ``observed_data`` -- the data of those observables, shape (n,);
* ``posterior_predictive`` -- replicated data at each draw (prediction plus the draw's
  noise), for those observables.

Chains are the emcee walkers of each posterior ensemble (walker ``w`` of ensemble
``e`` is chain ``e * n_walkers + w``); draws are the steps kept after burn-in and
thinning, the last ``n_draw`` of each ensemble when ensembles kept different numbers.
The posterior group's attribute ``sampler_coordinates`` lists the coordinates the
sampler moved in (``log10_<name>`` for a log-scale parameter), the columns of
``chains_<law>.h5``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["GROUPS", "PosteriorDraws", "posterior_name", "read_posterior", "write_posterior"]

#: the groups of the file, in ArviZ's order
GROUPS = ("posterior", "sample_stats", "log_likelihood", "observed_data", "posterior_predictive")


def posterior_name(key: str) -> str:
    """The netCDF file of one law's posterior draws."""
    return f"posterior_{key}.nc"


@dataclass(frozen=True)
class PosteriorDraws:
    """One law's posterior as arrays by group and variable name (see the module text).

    ``groups[g][name]`` has shape (chain, draw, ...) for the sampled groups and (n,) for
    ``observed_data``; ``attrs`` are the file's global attributes (law, units...).
    """

    groups: dict[str, dict[str, np.ndarray]]
    sampler_coordinates: tuple[str, ...] = ()
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def n_chains(self) -> int:
        return next(iter(self.groups["posterior"].values())).shape[0]

    @property
    def n_draws(self) -> int:
        return next(iter(self.groups["posterior"].values())).shape[1]

    def to_arviz(self) -> Any:
        """The ArviZ InferenceData of these draws (imports ArviZ, ~1-5 s the first time)."""
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # ArviZ 0.x's notice of 1.0
            import arviz as az

        present = {g: v for g, v in self.groups.items() if v}
        data = az.from_dict(**present, attrs=dict(self.attrs))  # type: ignore[arg-type]
        data.posterior.attrs["sampler_coordinates"] = json.dumps(list(self.sampler_coordinates))
        return data


def write_posterior(path: str | Path, draws: PosteriorDraws) -> Path:
    """Write ``draws`` as netCDF4 (h5netcdf, no ArviZ) to a temporary file, then rename it
    over ``path``, so a reader never sees half a file."""
    import os

    import h5netcdf

    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with h5netcdf.File(tmp, "w") as nc:
            for key, value in draws.attrs.items():
                nc.attrs[key] = value
            for name in GROUPS:
                variables = draws.groups.get(name) or {}
                if variables:
                    _write_group(nc, name, variables, draws)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _write_group(nc, name: str, variables: dict[str, np.ndarray], draws: PosteriorDraws) -> None:
    group = nc.create_group(name)
    sampled = name != "observed_data"
    if sampled:
        group.dimensions["chain"] = draws.n_chains
        group.dimensions["draw"] = draws.n_draws
        group.create_variable("chain", ("chain",), data=np.arange(draws.n_chains))
        group.create_variable("draw", ("draw",), data=np.arange(draws.n_draws))
    for var, values in variables.items():
        values = np.asarray(values, float)
        lead = ("chain", "draw") if sampled else ()
        extra = tuple(f"{var}_dim_{i}" for i in range(values.ndim - len(lead)))
        for dim, size in zip(extra, values.shape[len(lead) :], strict=True):
            if dim not in group.dimensions:
                group.dimensions[dim] = size
                group.create_variable(dim, (dim,), data=np.arange(size))
        group.create_variable(var, lead + extra, data=values)
    if name == "posterior":
        group.attrs["sampler_coordinates"] = json.dumps(list(draws.sampler_coordinates))


def read_posterior(path: str | Path) -> PosteriorDraws:
    """Read a ``posterior_<law>.nc`` back (h5py only; no ArviZ, no xarray)."""
    import h5py

    groups: dict[str, dict[str, np.ndarray]] = {}
    coordinates: tuple[str, ...] = ()
    with h5py.File(path, "r") as hf:
        attrs = {k: _plain(v) for k, v in hf.attrs.items() if not k.startswith("_")}
        for name in GROUPS:
            if name not in hf:
                continue
            group = hf[name]
            dims = {"chain", "draw"} | {k for k in group if "_dim_" in k}
            groups[name] = {k: np.asarray(group[k][()]) for k in group if k not in dims}
            if name == "posterior" and "sampler_coordinates" in group.attrs:
                coordinates = tuple(json.loads(_plain(group.attrs["sampler_coordinates"])))
    return PosteriorDraws(groups=groups, sampler_coordinates=coordinates, attrs=attrs)


def _plain(value: Any) -> Any:
    """An HDF5 attribute as a Python value (bytes -> str, 0-d arrays -> scalars)."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.ndarray) and value.size == 1:
        return value.item()  # a scalar attribute (h5netcdf writes it as one element)
    if isinstance(value, np.generic):
        return value.item()
    return value
