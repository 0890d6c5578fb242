name: tc
