# expect: must be a mapping
- experiment: bad
- scenes: []
