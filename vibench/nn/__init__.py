"""torch building blocks: backbones, fusion modules, heads and losses (no files, no CLI)."""
