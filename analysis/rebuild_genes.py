"""Rebuilds every genome's genes from an evolve log, whichever gene encoding it was written with
(`evolve --compact-genes` or the default), with the Python `mcap` reader and no mfea-rl code:
the reference for the compact encoding documented in `schemas/mfea_rl/v1/log.proto`
(`CompactGenes`) and `schemas/evolve-log.md`.

    python analysis/rebuild_genes.py LOG.mcap                 # genomes, genes and a digest
    python analysis/rebuild_genes.py COMPACT.mcap FULL.mcap   # checks both give the same genes

A reader holds the genes of the survivors of the last /generations message and of every genome
recorded since, in file order; a compact genome starts from one of those (a parent's genes, or
the SBX prediction from its crossover sibling) and says what differs.
"""

import hashlib
import sys

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def sibling_prediction(a, b, c):
    """The second SBX child of parents a and b whose first child is c, in binary64 as documented."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        beta = (2.0 * c - a - b) / (a - b)
        p = 0.5 * ((1.0 - beta) * a + (1.0 + beta) * b)
    p = np.where(a == b, c, p)
    p = np.where(np.isfinite(p), p, c)
    return np.where(p < 0.0, 0.0, np.where(p > 1.0, 1.0, p))


def genomes(path):
    """Yields (genome id, genes as a float64 array) in file order."""
    held = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, m in reader.iter_decoded_messages(
            topics=["/genomes", "/generations"], log_time_order=False
        ):
            if channel.topic == "/generations":
                survivors = {s.genome_id for s in m.survivors}
                held = {i: g for i, g in held.items() if i in survivors}
                continue
            if m.HasField("compact"):
                c = m.compact
                base = held[c.base]
                if c.sibling:
                    a, b = held[m.parents[0]], held[m.parents[1]]
                    predicted = sibling_prediction(a, b, base)
                    residual = np.array(c.residual, dtype=np.uint64)
                    genes = (predicted.view(np.uint64) ^ residual).view(np.float64)
                else:
                    genes = base.copy()
                genes[list(c.positions)] = list(c.values)
            else:
                genes = np.array(m.genes, dtype=np.float64)
            if len(genes):
                held[m.id] = genes
            yield m.id, genes


def digest(path):
    h = hashlib.sha256()
    count = 0
    for genome_id, genes in genomes(path):
        h.update(genome_id.to_bytes(8, "little"))
        h.update(genes.astype("<f8").tobytes())
        count += 1
    return count, h.hexdigest()


def main():
    if len(sys.argv) == 2:
        count, hexdigest = digest(sys.argv[1])
        print(f"{count} genomes, genes sha256 {hexdigest}")
        return
    compact, full = sys.argv[1], sys.argv[2]
    mismatched = 0
    count = 0
    for (i, g), (j, h) in zip(genomes(compact), genomes(full), strict=True):
        count += 1
        if i != j or g.tobytes() != h.tobytes():
            mismatched += 1
    print(f"{count} genomes, {mismatched} differ")
    sys.exit(1 if mismatched else 0)


if __name__ == "__main__":
    main()
