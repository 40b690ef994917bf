"""What a person looks at: takes a decider (a module, a coordinator, a scripted policy), gives
its episodes played back (``playback``) as MCAP recordings Foxglove opens (``recording``),
MP4 videos (``videos``), viewer-free rollouts (``rollout``), with the lit overview camera
(``overview``) and the 3-D scene (``scene3d``).
"""
