"""The 3D hand: kinematics, meshes, the viser scene per station, their registry, and
the API's authorised proxy to them (``docs/architecture.md``)."""
