"""Hardware side of the rehab console: device nodes, protocol, plants and rig profiles."""
