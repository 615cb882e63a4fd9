"""convex: mixing weights on the simplex, a softmax over agents for each embedding unit and a
softmax over units for the output, so the gain sum_a dQ_tot/dQ^a = sum_e w2_e elu'(h_e) sum_a w1_ae
lies in (0, 1] by construction: the mixer can weigh agents by state but cannot amplify the
utilities, which breaks the mixer's feedback loop (TD bootstraps from a Q_tot whose gain grew). The
mixer stays monotonic (positive weights) and non-linear (ELU, state-dependent weights and biases)."""

from __future__ import annotations

from recipe import stabilize
from recipe.stabilize.base import MixerStabilizer


class Convex(stabilize.Convex, MixerStabilizer):
    def weights(self, w1, w2):
        return w1.softmax(1), w2.softmax(-1)  # [B, N, E] over agents, [B, E] over units
