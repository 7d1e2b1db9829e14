"""The paper, as pure math: no I/O, no clocks, no module state.

Every function takes arrays (with optional leading batch dimensions) and frozen
parameter objects, so the same code serves one vehicle, a whole vectorised swarm
and the unit tests. The hot inner-loop laws are written once over components
(`numerics`): plain floats for one vehicle, numpy arrays for a batch.
"""
