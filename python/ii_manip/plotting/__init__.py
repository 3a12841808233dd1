"""Every figure of the package, and every matplotlib import: the one style (:mod:`.style`),
trajectories (:mod:`.trajectories`), the robustness study (:mod:`.robustness`), sweeps
(:mod:`.sweep`) and region maps (:mod:`.roa`). The modules take plain arrays and records and
import nothing of the layers that call them."""
