title: Policy comparison
