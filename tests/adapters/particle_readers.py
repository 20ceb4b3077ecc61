"""Read exported particle files back with real readers from the registry (never a home-made parser):
VTK's vtkXMLUnstructuredGridReader for ``.vtu``, the standard library's XML parser for the ``.pvd`` index,
MDAnalysis' LAMMPS dump reader for ``.dump``."""
from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def read_vtu(path: Path) -> dict:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(str(path))
    reader.Update()
    grid = reader.GetOutput()
    assert grid.GetNumberOfPoints() > 0, f"VTK read no points from {path}"
    out = {"points": vtk_to_numpy(grid.GetPoints().GetData()).astype(float),
           "cells": grid.GetNumberOfCells()}
    pd = grid.GetPointData()
    for k in range(pd.GetNumberOfArrays()):
        out[pd.GetArrayName(k)] = vtk_to_numpy(pd.GetArray(k))
    fd = grid.GetFieldData()
    for k in range(fd.GetNumberOfArrays()):
        out[fd.GetArrayName(k)] = vtk_to_numpy(fd.GetArray(k))[0]
    return out


def read_pvd(path: Path) -> list[tuple[float, dict]]:
    """[(timestep, read_vtu of its file)] in the collection's order."""
    root = ET.parse(path).getroot()
    return [(float(ds.get("timestep")), read_vtu(path.parent / ds.get("file")))
            for ds in root.iter("DataSet")]


def read_dump(path: Path, origin) -> list[dict]:
    """One dict per frame: step, positions (float32 in MDAnalysis), velocities, and the extra columns.
    MDAnalysis puts the box's lower corner at 0; ``origin`` (the domain's lower corner) is added back."""
    import MDAnalysis as mda

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")            # "Guessed all Masses", "no dt information"
        u = mda.Universe(str(path), topology_format="LAMMPSDUMP", format="LAMMPSDUMP",
                         lammps_coordinate_convention="unscaled",
                         additional_columns=["radius", "contacts", "role", "omegax", "omegay", "omegaz"])
        frames = []
        for ts in u.trajectory:
            frames.append({"step": int(ts.data["step"]), "positions": np.array(u.atoms.positions, float) + np.asarray(origin),
                           "velocities": np.array(ts.velocities, float),
                           **{k: np.array(ts.data[k]) for k in ("radius", "contacts", "role", "omegax")}})
    return frames
