# verbs/channel/: the channel protocol (tilewire::channel): slot rings
# written by RDMA with immediate data, credits returned by the reader,
# one hub polling every channel's completions; the receive pool.
tw_add_layer(channel SOURCES src/channel.cpp src/receive_pool.cpp PUBLIC_DEPS tilewire::job)
