"""The seal / chamber / pump adhesion model: ground truth for simulation (specs/adhesion_model.md).

Implements steps A-G for a CROMSCI-like robot:

A. the chassis plane through the three wheel contacts (each on the highest
   asperity under its patch);
B. the gap under every outer-seal sample: micro-gap to the conformed envelope
   (grey closing of the surface with the seal tube's paraboloid, computed once
   per wall), lift-off where the lip cannot reach, and the latent sub-grid
   roughness gap c_r Sq_sub exp(-q / q_0) that depends on the contact pressure;
C. Level-1 seal conductances: the seal is sampled by radial lines; each line
   is a series path (laminar a = 12 mu int dr / (g^3 r dtheta), orifice
   b = rho / (2 (C_d g_min l)^2)); lines of one chamber act in parallel.
   Linear defects (cracks, joints) that cross the seal are ducts of their own
   width and depth (g = w, l = d, spec B2) along their real path, however
   oblique: radial lines alone miss oblique channels (the Level-2 Reynolds
   solve in :mod:`travmap.adhesion.physics.validation` shows it);
D. the steady pneumatic network: 7 chambers, inter-chamber inner seals, valves
   to the reservoir, the pump curve; ideal regulators hold u_set until a valve
   saturates; steps B-D iterate ``network_iterations`` times;
E. chamber forces, seal elastic load and pressure share, gravity with the
   peeling moment, the statically determinate wheel loads;
F. S_A (the paper's eq. 1) from F_z and the point of downforce;
G. the safety margins and the drop-off flag with its causes.

Modules: ``layout`` (seal sampling geometry), ``envelope`` (what the seal can touch; the
prepared wall), ``flow`` (gap flow laws), ``network`` (the pneumatic steady state), ``kernel``
(steps A-D compiled), ``model`` (evaluate, steps E-G), ``validation`` (numpy and Reynolds
references for tests).
"""

from travmap.adhesion.physics.envelope import PreparedWall, conformed_envelope, prepare_wall
from travmap.adhesion.physics.flow import duct_flow, gap_flow, slit_coefficients
from travmap.adhesion.physics.layout import SealLayout, seal_margin_m, seal_on_wall
from travmap.adhesion.physics.model import (
    CAUSE_DETACH,
    CAUSE_LIFTOFF_CLIMB,
    CAUSE_NAMES,
    CAUSE_SLIP,
    GRAVITY_M_S2,
    AdhesionResult,
    dropoff_score_limit,
    evaluate,
    evaluate_uniform_gaps,
    gravity_components,
    gravity_holds,
    nominal_downforce,
)
from travmap.adhesion.physics.network import N_PRESSURE_LEVELS

__all__ = [
    "CAUSE_DETACH",
    "CAUSE_LIFTOFF_CLIMB",
    "CAUSE_NAMES",
    "CAUSE_SLIP",
    "GRAVITY_M_S2",
    "N_PRESSURE_LEVELS",
    "AdhesionResult",
    "PreparedWall",
    "SealLayout",
    "conformed_envelope",
    "dropoff_score_limit",
    "duct_flow",
    "evaluate",
    "evaluate_uniform_gaps",
    "gap_flow",
    "gravity_components",
    "gravity_holds",
    "nominal_downforce",
    "prepare_wall",
    "seal_margin_m",
    "seal_on_wall",
    "slit_coefficients",
]
