name: direct
id: direct_0
