"""The planar trackers on the horizontal slice, one module per part of the thesis:

:mod:`.occlusion`    occlusion edges: t_r.v, t_esc, the conservative optimum (section 3.4.1)
:mod:`.surfaces`     FoV and range edges (section 3.4.2)
:mod:`.heading`      target velocity, heading probabilities, combination (section 3.5)
:mod:`.gaps`         the gap edges and zones as geometry (sections 3.1, 3.5.1)
:mod:`.constraints`  the feasible region L and its best vertex (section 3.6)
:mod:`.recovery`     local target recovery (section 3.6.3)
:mod:`.tracker`      the 2-D vantage tracker (chapter 3)
:mod:`.baselines`    the SDE and servo baselines (section 3.7.1)
:mod:`.reference`    eqs. 3.6-3.11 as printed, the check of :mod:`.occlusion`
:mod:`.visibility`, :mod:`.lookout`, :mod:`.stealth`  the stealth tracker (chapter 4)
"""
