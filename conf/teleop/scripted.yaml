# The task's scripted expert (random per episode, seeded from record.seed).
name: scripted
