"""The structure: a dolfinx linear-elastic solver on gmsh meshes with named groups.

Modules
-------
- :mod:`structure.domain`: read a ``.msh`` by physical-group name; ordered facet sets that turn
  per-facet or per-quadrature-point tractions into nodal forces (the coupling's interface).
- :mod:`structure.model`: :class:`~structure.model.ElasticModel` (static, modal with SLEPc,
  dynamic Newmark / generalised-alpha with Rayleigh damping), reactions, XDMF output.
- :mod:`structure.analytic`: beam references (Euler-Bernoulli + Timoshenko, Cowper kappa,
  cantilever frequencies with added mass) in plain numpy.
- :mod:`structure.loads`: analytic surface loads (line load, half-surface pressure,
  hydrostatic, Morison) evaluated at given points.
- :mod:`structure.time_schemes`: Newmark and generalised-alpha parameters.

Only ``domain`` and ``model`` import dolfinx, so a dolfinx upgrade touches those two files. This
package never imports ``fluid`` or ``coupling``; it takes plain numbers and numpy arrays.
"""
