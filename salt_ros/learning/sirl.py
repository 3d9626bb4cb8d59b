"""SIRL: an intent-conditioned similarity encoder learned from a person's triplet answers.

phi = E(Phi(g); intent) maps an object's hand-engineered feature vector Phi(g) (m dims) and a
one-hot intent to an n-dim embedding, n < m; similarity is the L2 distance between embeddings.
A person (here the catalog's simulated human) is shown three objects and names the two most
alike, g and g+; the third is g-. Training minimises the symmetric triplet loss of the paper,
L_trip(g, g+, g-) + L_trip(g+, g, g-), with L_trip(a, p, n) = max(0, |a - p| - |a - n| + margin).

Only part of the C(N, 3) triplets of each intent are shown (``triplets_per_intent``): the rest
measure how well the encoder generalises to questions it was never asked.

Command line (``salt_train_sirl``): trains one encoder per seed and writes the first to the
kitchen model folder with its manifest.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from torch import nn
from tqdm import tqdm

from salt_ros.learning.networks import mlp
from salt_ros.similarity.catalog import ObjectCatalog
from salt_ros.similarity.sirl import KIND, catalog_description, one_hot, sirl_filename


class SirlEncoder(nn.Module):
    """E(Phi(g); intent): features [B, m] and one-hot intents [B, k] -> embeddings [B, n].

    The intent first weighs each feature (a softplus gate per intent and feature: which
    properties matter for it), then an MLP sees the weighted features and the intent.
    """

    def __init__(
        self,
        n_features: int,
        n_intents: int,
        out_dim: int,
        hidden: int,
        layers: int,
        gate: bool = True,
    ):
        super().__init__()
        self.n_features = n_features
        self.n_intents = n_intents
        self.out_dim = out_dim
        self.use_gate = gate  # False: the plain MLP on (features, intent)
        self.gate = nn.Linear(n_intents, n_features)
        self.net = mlp(n_features + n_intents, hidden, layers, out_dim, "tanh")

    def forward(self, features: torch.Tensor, intent: torch.Tensor) -> torch.Tensor:
        """Embeddings of the objects under the intents."""
        if self.use_gate:
            features = features * nn.functional.softplus(self.gate(intent))
        return self.net(torch.cat([features, intent], dim=-1))


@dataclass
class SirlConfig:
    """Settings of SIRL training (the ``sirl`` section of params/kitchen_similarity.yaml)."""

    embedding_dim: int = 6
    hidden: int = 64
    layers: int = 2
    gate: bool = True  # weigh features by the intent before the MLP
    margin: float = 1.0
    lr: float = 3e-3
    weight_decay: float = 1e-3
    epochs: int = 1500
    triplets_per_intent: int = 90
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])

    @classmethod
    def from_dict(cls, d: dict) -> SirlConfig:
        """Build from a config mapping (unknown keys raise TypeError)."""
        cfg = cls(**d)
        if not (0 < cfg.embedding_dim and cfg.hidden > 0 and cfg.layers >= 0):
            raise ValueError("embedding_dim and hidden must be > 0, layers >= 0")
        if not (cfg.epochs > 0 and cfg.triplets_per_intent > 0 and cfg.seeds):
            raise ValueError("epochs and triplets_per_intent must be > 0, seeds non-empty")
        return cfg


def labelled_triplets(
    catalog: ObjectCatalog, per_intent: int, generator: torch.Generator
) -> tuple[dict[str, list[tuple[str, str, str]]], dict[str, list[tuple[str, str, str]]]]:
    """Per intent, the simulated human's answers (g, g+, g-): shown ones and held-out ones."""
    all_triplets = list(itertools.combinations(catalog.ids, 3))
    shown, held = {}, {}
    for text in catalog.intent_texts:
        human = catalog.human(text)
        order = torch.randperm(len(all_triplets), generator=generator).tolist()
        answers = [human.most_similar_pair(all_triplets[i]) for i in order]
        n = min(per_intent, len(answers))
        shown[text], held[text] = answers[:n], answers[n:]
    return shown, held


def _tensors(catalog: ObjectCatalog, triplets: dict[str, list[tuple[str, str, str]]]):
    """Features of g, g+, g- [T, m] each, and the one-hot intents [T, k]."""
    slots: list[list[torch.Tensor]] = [[], [], []]
    intents = [torch.zeros(0, len(catalog.intents))]
    for text, items in triplets.items():
        for k in range(3):
            slots[k].append(catalog.feature_matrix([t[k] for t in items]))
        intents.append(one_hot(catalog, text, len(items)))
    empty = torch.zeros(0, len(catalog.features))
    g, gp, gn = (torch.cat([empty, *s]) for s in slots)
    return g, gp, gn, torch.cat(intents)


def symmetric_triplet_loss(
    e_g: torch.Tensor, e_pos: torch.Tensor, e_neg: torch.Tensor, margin: float
) -> torch.Tensor:
    """Mean of L_trip(g, g+, g-) + L_trip(g+, g, g-) over a batch of embeddings."""
    d_pair = (e_g - e_pos).norm(dim=-1)
    first = torch.relu(d_pair - (e_g - e_neg).norm(dim=-1) + margin)
    second = torch.relu(d_pair - (e_pos - e_neg).norm(dim=-1) + margin)
    return (first + second).mean()


def triplet_accuracy(encoder: nn.Module, tensors) -> float:
    """Fraction of triplets whose g, g+ pair is the encoder's closest pair too."""
    g, gp, gn, it = tensors
    if g.shape[0] == 0:
        return float("nan")
    with torch.no_grad():
        a, p, n = encoder(g, it), encoder(gp, it), encoder(gn, it)
        d_ap = (a - p).norm(dim=-1)
        ok = (d_ap < (a - n).norm(dim=-1)) & (d_ap < (p - n).norm(dim=-1))
    return float(ok.double().mean())


def train_sirl(
    catalog: ObjectCatalog, cfg: SirlConfig, seed: int, progress: bool = True
) -> tuple[SirlEncoder, dict]:
    """Train one encoder on the simulated human's answers; returns it and its record."""
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    shown, held = labelled_triplets(catalog, cfg.triplets_per_intent, gen)
    train, test = _tensors(catalog, shown), _tensors(catalog, held)
    enc = SirlEncoder(
        len(catalog.features),
        len(catalog.intents),
        cfg.embedding_dim,
        cfg.hidden,
        cfg.layers,
        cfg.gate,
    )
    opt = torch.optim.AdamW(enc.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    g, gp, gn, it = train
    bar = tqdm(range(cfg.epochs), desc=f"SIRL seed {seed}", disable=not progress, leave=False)
    loss = torch.tensor(float("nan"))
    for _ in bar:
        loss = symmetric_triplet_loss(enc(g, it), enc(gp, it), enc(gn, it), cfg.margin)
        opt.zero_grad()
        loss.backward()
        opt.step()
    enc.eval()
    record = {
        "seed": seed,
        "final_loss": float(loss.detach()),
        "triplets_shown": int(g.shape[0]),
        "triplets_held_out": int(test[0].shape[0]),
        "train_triplet_accuracy": triplet_accuracy(enc, train),
        "held_out_triplet_accuracy": triplet_accuracy(enc, test),
    }
    return enc, record


def train_and_save(
    catalog: ObjectCatalog, cfg: SirlConfig, folder: Path, progress: bool = True
) -> list[dict]:
    """Train every configured seed and save each encoder with its manifest entry."""
    from salt_ros.core.model_store import save_model

    records = []
    for seed in tqdm(cfg.seeds, desc="SIRL seeds", disable=not progress):
        enc, rec = train_sirl(catalog, cfg, seed, progress)
        save_model(
            enc,
            folder,
            sirl_filename(seed),
            kind=KIND,
            env_description=catalog_description(catalog),
            config=asdict(cfg),
            seed=seed,
            metrics=rec,
            input_dim=len(catalog.features) + len(catalog.intents),
        )
        records.append(rec)
    return records


def main(argv: list[str] | None = None) -> None:
    """Command line: train SIRL encoders on the catalog's simulated humans and export them."""
    from salt_ros.core.config import load_stage_config, stage_parser
    from salt_ros.core.model_store import shipped_model_dir

    ap = stage_parser(__doc__)
    ap.set_defaults(config="params/kitchen_similarity.yaml")
    ap.add_argument("--out", default=None, help="model folder (default: the shipped one)")
    args = ap.parse_args(argv)
    cfg = load_stage_config(args)
    catalog = ObjectCatalog.load(cfg.get("catalog"))
    folder = Path(args.out) if args.out else shipped_model_dir("kitchen")
    records = train_and_save(catalog, SirlConfig.from_dict(cfg["sirl"]), folder)
    for r in records:
        print(
            f"seed {r['seed']}: loss {r['final_loss']:.4f}, triplet accuracy shown "
            f"{r['train_triplet_accuracy']:.3f}, held out {r['held_out_triplet_accuracy']:.3f}"
        )
    print(f"wrote {len(records)} encoders to {folder}")


if __name__ == "__main__":
    main()
