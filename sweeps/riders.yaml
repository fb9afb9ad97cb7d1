description: the forward posture, ridden by the nominal rider and by p1 (2 cells, a few seconds)
scenarios: [../scenarios/postures/forward.yaml]   # files or folders, relative to this file
riders: [nominal, p1]
