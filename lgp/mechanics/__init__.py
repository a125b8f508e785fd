"""Force models of the joints of a forceful kinematic chain (paper Sec. IV-B).

One model per module, each written once for numpy (leading batch axis, for Monte-Carlo) and for
CasADi symbols (for the NLPs): ``limit_surface`` (circular patches, grasps, pushes),
``friction_cone`` (polygonal patches with corners), ``beam`` (corner normal forces of a weighted
beam), ``torque`` (joint torque limits) and ``impedance`` (wrench <-> target pose offset).
Every stability model returns a signed margin (>= 0 means stable).
"""
