"""Exodus II test files written with the netCDF4 library (the reference netCDF
implementation; VolViz reads them with scipy and h5py), in the layout of the Exodus II
manual's netCDF appendix: one element block per entry of ``blocks``, every time step."""

from __future__ import annotations

import numpy as np

LEN_NAME = 33


def _names(nc, var, dim, names):
    nc.createDimension(dim, len(names))
    v = nc.createVariable(var, "S1", (dim, "len_name"))
    chars = np.zeros((len(names), LEN_NAME), "S1")
    for k, name in enumerate(names):
        chars[k, : len(name)] = np.frombuffer(name.encode(), "S1")
    v[:] = chars


def write_exodus(path, points, blocks, times, nodal=None, elemental=None, fmt="NETCDF4", old_nodal_layout=False):
    """blocks: list of (elem_type, (C, k) 0-based nodes); nodal: name -> (T, P) values;
    elemental: name -> list over blocks of (T, C_b) values (None: not on that block)."""
    import netCDF4

    nodal, elemental = nodal or {}, elemental or {}
    with netCDF4.Dataset(path, "w", format=fmt) as nc:
        nc.title = "VolViz test mesh"
        nc.api_version = np.float32(8.1)
        nc.version = np.float32(8.1)
        nc.floating_point_word_size = np.int32(8)
        nc.createDimension("len_name", LEN_NAME)
        nc.createDimension("num_dim", 3)
        nc.createDimension("num_nodes", len(points))
        nc.createDimension("num_elem", sum(len(c) for _, c in blocks))
        nc.createDimension("num_el_blk", len(blocks))
        nc.createDimension("time_step", None)
        for a, axis in enumerate("xyz"):
            nc.createVariable(f"coord{axis}", "f8", ("num_nodes",))[:] = points[:, a]
        for b, (elem_type, cells) in enumerate(blocks, start=1):
            nc.createDimension(f"num_el_in_blk{b}", len(cells))
            nc.createDimension(f"num_nod_per_el{b}", cells.shape[1])
            connect = nc.createVariable(f"connect{b}", "i4", (f"num_el_in_blk{b}", f"num_nod_per_el{b}"))
            connect.elem_type = elem_type
            connect[:] = cells + 1
        nc.createVariable("time_whole", "f8", ("time_step",))[:] = np.asarray(times, float)
        if nodal:
            _names(nc, "name_nod_var", "num_nod_var", list(nodal))
            if old_nodal_layout:
                v = nc.createVariable("vals_nod_var", "f8", ("time_step", "num_nod_var", "num_nodes"))
                v[:] = np.stack(list(nodal.values()), axis=1)
            else:
                for k, values in enumerate(nodal.values(), start=1):
                    nc.createVariable(f"vals_nod_var{k}", "f8", ("time_step", "num_nodes"))[:] = values
        if elemental:
            _names(nc, "name_elem_var", "num_elem_var", list(elemental))
            for k, per_block in enumerate(elemental.values(), start=1):
                for b, values in enumerate(per_block, start=1):
                    if values is not None:
                        v = nc.createVariable(f"vals_elem_var{k}eb{b}", "f8", ("time_step", f"num_el_in_blk{b}"))
                        v[:] = values
