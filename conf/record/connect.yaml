mode: connect
decimate: 10
figures: true
url: rerun+http://127.0.0.1:9876/proxy
