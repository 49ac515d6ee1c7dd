"""Live speech: audio blocks in, EMA, muscle activations and the simulated articulators out,
frame by frame (``artic stream``).

- :mod:`~artic_sim.stream.features`: LSF / spectral features as the samples arrive;
- :mod:`~artic_sim.stream.network`: the causal TCN with per-layer state buffers;
- :mod:`~artic_sim.stream.session`: :class:`StreamSession`, every stage per block, timed;
- :mod:`~artic_sim.stream.run`: the sources (file, stdin PCM, microphone) and the outputs.
"""
