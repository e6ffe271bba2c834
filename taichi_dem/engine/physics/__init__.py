"""The contact law, its geometry, the force passes and the integrators: ``ti.func``s."""
